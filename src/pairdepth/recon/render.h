#pragma once
// Pictures of triangle meshes: what `pairdepth fuse`, `pairdepth mesh-distance --out` and the
// demo's report show of a reconstruction. A software rasteriser with a z-buffer: Open3D's
// renderer (Filament) needs a display, and t::geometry::RaycastingScene::CastRays returns no
// hits in Debian's Open3D 0.16 build, so neither can make these pictures here.
//
// Conventions: the camera is a PinholeCamera (OpenCV's: x right, y down, z forward, metres;
// pixel (u, v) covers [u - 0.5, u + 0.5) x [v - 0.5, v + 0.5)); camera_from_mesh maps mesh
// coordinates into the camera's frame. Depth is z in the camera frame.

#include <opencv2/core.hpp>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/mesh.h"
#include "pairdepth/geometry/rigid3d.h"

namespace pairdepth {

struct RenderOptions {
  cv::Scalar background = cv::Scalar(40, 40, 40);  // BGR, where no surface is seen
  // Lambert shading with a light at the camera: the vertex colours (grey 0.8 without them)
  // times ambient + (1 - ambient) |cos| of the angle between the interpolated vertex normal
  // and the view ray (both faces are lit: fused meshes are not always oriented).
  bool shade = true;
  double ambient = 0.25;  // in [0, 1]; a heat-map uses more, so colours stay near the bar's
};

// Renders the mesh from `camera` with a z-buffer: CV_8UC3 BGR of the camera's size.
// Lens distortion: vertices are projected with the camera's model (Project) and triangles
// are rasterised as straight-edged triangles between the projected vertices, with depth
// interpolated perspective-correctly. A triangle with a vertex farther off-axis than the
// image's corners by 1.5x (where a distortion polynomial stops being meaningful) is projected
// through the ideal pinhole instead. Triangles are clipped at a near plane z = 1 cm, so
// parts behind the camera are not drawn. Runs on GetNumThreads() threads (bands of rows).
cv::Mat RenderMesh(const TriangleMesh& mesh, const PinholeCamera& camera,
                   const Rigid3d& camera_from_mesh, const RenderOptions& options = {});

// The depth the rasteriser sees (CV_32FC1 metres, 0 = no surface): for tests and for
// comparing renderings with depth frames.
cv::Mat RenderMeshDepth(const TriangleMesh& mesh, const PinholeCamera& camera,
                        const Rigid3d& camera_from_mesh);

// The default view of a mesh in the commands' pictures: a 640x480 undistorted camera of 60
// degrees horizontal field of view (fx = fy = 554.3) at the identity pose (meshes from
// `pairdepth fuse` are in the first camera's frame, so this is that camera's view), moved
// back along its optical axis (-z) just as far as it takes for the mesh's bounding box to
// lie in front of it and inside the image. Writes the pose to *camera_from_mesh.
PinholeCamera DefaultMeshView(const TriangleMesh& mesh, Rigid3d* camera_from_mesh);

}  // namespace pairdepth
