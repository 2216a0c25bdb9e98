#pragma once
// Distances between two triangle meshes, as the paper's section 6 measures reconstruction
// quality (the mean surface distance of a mesh fused from raw or denoised LQ depth to the
// HQ mesh) and the per-vertex distances of its heat-maps. All distances are metres, from
// points of one mesh to the nearest point on the other's triangles (not to its vertices),
// in the frame both meshes share (no alignment is done here).

#include <cstddef>
#include <cstdint>
#include <vector>

#include "pairdepth/geometry/mesh.h"

namespace pairdepth {

// Order statistics of the point-to-surface distances of one direction, metres.
struct DistanceSummary {
  size_t points = 0;  // points in the figures below (the outliers are not)
  double mean_m = 0, median_m = 0, p95_m = 0, rms_m = 0, max_m = 0;
  double share_beyond = 0;  // share of points farther than MeshDistanceOptions::beyond_m
  // Points farther than MeshDistanceOptions::max_distance_m (when > 0), left out of all the
  // figures above: parts of one mesh the other does not cover at all.
  size_t outliers = 0;
};

struct MeshDistanceOptions {
  double beyond_m = 0.010;  // share_beyond counts points farther than this
  // Points where distances are measured: 0 = the vertices of each mesh; N > 0 = N points
  // per mesh drawn uniformly over its surface by area (a triangle gets samples in
  // proportion to its area, uniformly inside it). Area-uniform sampling makes the figures
  // independent of how finely each mesh is triangulated, which matters when comparing TSDF
  // meshes (vertices every voxel) with other tools' (decimated, adaptive) meshes; vertex
  // figures weight finely triangulated parts more.
  size_t samples = 0;
  uint64_t seed = 1;  // of the area sampling (the same seed gives the same points)
  // > 0: points farther than this from the other surface are outliers: counted in
  // DistanceSummary::outliers and left out of every other figure of the summary (the
  // per-vertex distances keep them). 0 = none.
  double max_distance_m = 0;

  // Throws CheckError naming the first bad field (negative or non-finite distance).
  void Check() const;
};

struct MeshDistanceResult {
  DistanceSummary a_to_b, b_to_a;           // from points of A to B's surface, and back
  std::vector<double> a_vertex_distance_m;  // per vertex of A, to B's surface (the heat-map)
  double seconds = 0;                       // wall time of ComputeMeshDistance
};

// Point-to-surface distances with Open3D's t::geometry::RaycastingScene::ComputeDistance
// (Embree's closest-point query: the exact distance to the nearest triangle), on
// GetNumThreads() threads. Coordinates are shifted to the centre of A's bounding box before
// they go to Embree's float32, so meshes far from the origin keep their precision. Throws
// CheckError when either mesh has no triangles (or fails TriangleMesh::Check).
MeshDistanceResult ComputeMeshDistance(const TriangleMesh& a, const TriangleMesh& b,
                                       const MeshDistanceOptions& options = {});

// The distance of each point to the surface of `mesh` (metres), as ComputeMeshDistance
// measures it. CheckError when the mesh has no triangles.
std::vector<double> PointsToSurfaceDistance(const std::vector<Eigen::Vector3d>& points,
                                            const TriangleMesh& mesh);

// Summary of a sample of distances (metres) with `options`' beyond_m and max_distance_m.
DistanceSummary SummarizeDistances(std::vector<double> distance_m,
                                   const MeshDistanceOptions& options);

// `mesh` with its vertex colours replaced by `distance_m` (one per vertex, metres) through
// the error colour map of the project's heat-maps (OpenCV's Inferno, as io/visualize.h's
// ColorizeError and ColorBar(…, cv::COLORMAP_INFERNO, …)) over [0, max_m]: 0 is the map's
// dark end, max_m and beyond its bright end, quantised to the map's 256 entries. Throws
// CheckError when the counts differ or max_m <= 0.
TriangleMesh ColorByDistance(const TriangleMesh& mesh, const std::vector<double>& distance_m,
                             double max_m);

// Points drawn uniformly by area over the triangles of `mesh` (see
// MeshDistanceOptions::samples), deterministic for a seed. CheckError on a mesh of zero area.
std::vector<Eigen::Vector3d> SampleSurface(const TriangleMesh& mesh, size_t count, uint64_t seed);

}  // namespace pairdepth
