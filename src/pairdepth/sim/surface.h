#pragma once
// The figure's true surface as a triangle mesh: the exact shapes the ray caster renders
// (Scene::FigurePrimitivesAt), tessellated, for comparing fused meshes with the truth
// (the chair-turn take's truth/surface.ply, docs/simulator.md).

#include "pairdepth/geometry/mesh.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/sim/scene.h"

namespace pairdepth {

// The figure's surface at time t as a closed triangle mesh per part, merged, in the frame of
// `world_from_camera`'s camera (x right, y down, z forward, metres), with the triangles of
// each part that lie inside another part removed (their centroids tested against the other
// parts' analytic shapes), so only the outer surface remains. Chord error at most
// max_chord_error_m (in (0, 0.1]): every point of a triangle lies within it of the part's
// true surface, and the triangles' vertices lie on it. Counter-clockwise seen from outside.
// Triangles crossing another part's surface are split (to edges of half the chord error)
// before the test, so the outline of what is removed follows the parts' intersections;
// the split triangles meet their unsplit neighbours at T-junctions (gaps within the chord
// error), so the mesh is not watertight. No colours. Empty when the scene has no figure.
// About 250 k triangles for a person on a chair at 1 mm; a fraction of a second.
TriangleMesh FigureSurface(const Scene& scene, double t_s, const Rigid3d& world_from_camera,
                           double max_chord_error_m = 0.001);

// One primitive alone, closed (no triangles removed), in the world frame; for tests.
TriangleMesh TessellatePrimitive(const FigurePrimitive& primitive, double max_chord_error_m);

}  // namespace pairdepth
