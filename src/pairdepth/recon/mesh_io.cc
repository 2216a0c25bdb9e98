#include "pairdepth/recon/mesh_io.h"

#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/TriangleMeshIO.h>
#include <open3d/utility/Logging.h>
#include <unistd.h>

#include <cstdio>
#include <system_error>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

// Collects what the readers' C code prints on stderr (RPly reports a broken PLY there, line
// by line) while it is alive, so that a bad file gives one message naming it, with the
// reader's reason, instead of loose lines before it.
class StderrCapture {
 public:
  StderrCapture() {
    std::fflush(stderr);
    file_ = std::tmpfile();
    saved_ = file_ != nullptr ? dup(STDERR_FILENO) : -1;
    if (saved_ >= 0 && dup2(fileno(file_), STDERR_FILENO) < 0) {
      close(saved_);
      saved_ = -1;
    }
  }
  ~StderrCapture() { Finish(); }
  StderrCapture(const StderrCapture&) = delete;
  StderrCapture& operator=(const StderrCapture&) = delete;

  // Restores stderr; returns the first line that was printed ("" if none).
  std::string Finish() {
    std::string line;
    if (saved_ >= 0) {
      std::fflush(stderr);
      dup2(saved_, STDERR_FILENO);
      close(saved_);
      saved_ = -1;
      std::rewind(file_);
      char buffer[512];
      if (std::fgets(buffer, sizeof buffer, file_) != nullptr) line = buffer;
      while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    }
    if (file_ != nullptr) std::fclose(file_);
    file_ = nullptr;
    return line;
  }

 private:
  std::FILE* file_ = nullptr;
  int saved_ = -1;
};

}  // namespace

TriangleMesh ReadMesh(const std::filesystem::path& path) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) {
    THROW_INPUT_ERROR << path.string() << ": no such mesh file";
  }
  open3d::geometry::TriangleMesh loaded;
  open3d::io::ReadTriangleMeshOptions options;
  options.print_progress = false;
  // Open3D's warnings ("Read PLY failed") go to stdout, which is for results: the message
  // below says it.
  open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error);
  StderrCapture capture;
  const bool read = open3d::io::ReadTriangleMesh(path.string(), loaded, options);
  const std::string reason = capture.Finish();
  if (!read) {
    THROW_INPUT_ERROR << path.string()
                      << ": not a mesh file Open3D can read (PLY, OBJ, STL, OFF, GLTF)"
                      << (reason.empty() ? "" : ": " + reason);
  }
  if (loaded.triangles_.empty()) {
    THROW_INPUT_ERROR << path.string() << ": the mesh has no triangles";
  }
  TriangleMesh mesh;
  mesh.vertices = loaded.vertices_;
  mesh.triangles = loaded.triangles_;
  if (loaded.HasVertexColors()) mesh.colors = loaded.vertex_colors_;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    if (!v.allFinite()) THROW_INPUT_ERROR << path.string() << ": a vertex is not finite";
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || t[k] >= static_cast<int>(mesh.vertices.size())) {
        THROW_INPUT_ERROR << path.string() << ": a triangle indexes vertex " << t[k] << " of "
                          << mesh.vertices.size();
      }
    }
  }
  return mesh;
}

}  // namespace pairdepth
