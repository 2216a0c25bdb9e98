// pairdepth mesh-distance A B [--samples N] [--beyond-mm 10] [--max-distance-mm D]
//                         [--out PREFIX [--heat-max-mm 44] [--force]] [--json]:
// the distances between two meshes both ways (the paper's reconstruction figure: the mean
// distance of a mesh fused from LQ depth to the HQ mesh), and A's distance heat-map.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <system_error>
#include <utility>

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/recon/mesh_distance.h"
#include "pairdepth/recon/mesh_io.h"
#include "pairdepth/recon/render.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

Json SummaryToJson(const DistanceSummary& s) {
  return Json{{"points", s.points},
              {"mean_mm", 1e3 * s.mean_m},
              {"median_mm", 1e3 * s.median_m},
              {"p95_mm", 1e3 * s.p95_m},
              {"rms_mm", 1e3 * s.rms_m},
              {"max_mm", 1e3 * s.max_m},
              {"share_beyond", s.share_beyond},
              {"outliers", s.outliers}};
}

std::string SummaryRow(const char* name, const DistanceSummary& s, bool outliers) {
  char row[256];
  std::snprintf(row, sizeof row, "%-8s %9zu %8.2f %8.2f %8.2f %8.2f %8.2f %8.1f %%", name, s.points,
                1e3 * s.mean_m, 1e3 * s.median_m, 1e3 * s.p95_m, 1e3 * s.rms_m, 1e3 * s.max_m,
                100.0 * s.share_beyond);
  std::string out = row;
  if (outliers) out += " " + std::to_string(s.outliers);
  return out + "\n";
}

class MeshDistanceCommand : public Command {
 public:
  std::string Name() const override { return "mesh-distance"; }
  std::string Description() const override {
    return "Distances between two meshes both ways (mean, median, 95th percentile, RMS, share "
           "beyond a threshold, in mm), and A's distance heat-map as a coloured PLY and a PNG";
  }
  void Register(CLI::App* app) override {
    app->add_option("a", a_, "Mesh A (PLY, OBJ, STL, OFF, GLTF): e.g. fused from LQ depth")
        ->required();
    app->add_option("b", b_, "Mesh B, the reference: e.g. fused from HQ depth")->required();
    app->add_option("--out", out_,
                    "Write PREFIX.ply (A coloured by its distance to B) and PREFIX.png (its "
                    "rendering with a colour bar)");
    app->add_flag("--force", force_, "Replace PREFIX.ply / PREFIX.png if they exist");
    app->add_flag("--json", json_, "Print the figures as one JSON object instead of a table");
    OptionsBinder& b = NewBinder(app);
    b.Add("samples", &options_.samples,
          "Measure at N points per mesh drawn uniformly by area (independent of how finely "
          "each mesh is triangulated); 0 = at the vertices");
    b.Add("seed", &options_.seed, "Seed of the area sampling");
    b.Add("beyond-mm", &beyond_mm_, "The table's share of points farther than this, mm");
    b.Add("max-distance-mm", &max_distance_mm_,
          "Points farther than this are outliers: counted apart, left out of the figures; "
          "0 = none");
    b.Add("heat-max-mm", &heat_max_mm_, "The heat-map's colour scale ends at this distance, mm");
  }

  int Run() override {
    if (!(std::isfinite(beyond_mm_) && beyond_mm_ >= 0.0)) {
      THROW_INPUT_ERROR << "--beyond-mm: must be >= 0, got " << beyond_mm_;
    }
    if (!(std::isfinite(max_distance_mm_) && max_distance_mm_ >= 0.0)) {
      THROW_INPUT_ERROR << "--max-distance-mm: must be >= 0 (0 = no outliers), got "
                        << max_distance_mm_;
    }
    if (!(std::isfinite(heat_max_mm_) && heat_max_mm_ > 0.0)) {
      THROW_INPUT_ERROR << "--heat-max-mm: must be > 0, got " << heat_max_mm_;
    }
    options_.beyond_m = 1e-3 * beyond_mm_;
    options_.max_distance_m = 1e-3 * max_distance_mm_;
    fs::path ply, png;
    if (!out_.empty()) {  // before reading anything: fail fast
      ply = out_ + ".ply";
      png = out_ + ".png";
      const fs::path folder = ply.parent_path().empty() ? fs::path(".") : ply.parent_path();
      std::error_code error;
      if (!fs::is_directory(folder, error)) {
        THROW_INPUT_ERROR << "--out " << out_ << ": folder " << folder.string()
                          << " does not exist";
      }
      CheckOutputPathFree(ply, force_);
      CheckOutputPathFree(png, force_);
    }
    const TriangleMesh a = ReadMesh(a_);
    const TriangleMesh b = ReadMesh(b_);
    for (const auto& [mesh, path] : {std::pair(&a, &a_), std::pair(&b, &b_)}) {
      if (!(mesh->Area() > 0.0))
        THROW_INPUT_ERROR << *path << ": the mesh's triangles have no area";
    }
    const MeshDistanceResult result = ComputeMeshDistance(a, b, options_);

    if (!out_.empty()) WriteHeatMap(a, result, ply, png);
    const bool outliers = options_.max_distance_m > 0.0;
    if (json_) {
      Json out{{"a", a_},
               {"b", b_},
               {"points", options_.samples > 0 ? "area samples" : "vertices"},
               {"samples", options_.samples},
               {"beyond_mm", beyond_mm_},
               {"max_distance_mm", max_distance_mm_},
               {"a_to_b", SummaryToJson(result.a_to_b)},
               {"b_to_a", SummaryToJson(result.b_to_a)},
               {"seconds", result.seconds},
               {"threads", GetNumThreads()}};
      if (!out_.empty()) out["wrote"] = {ply.string(), png.string()};
      PrintText(out.dump(2), true);
      return 0;
    }
    Print("A: %s (%zu vertices, %zu triangles)\nB: %s (%zu vertices, %zu triangles)\n", a_.c_str(),
          a.vertices.size(), a.triangles.size(), b_.c_str(), b.vertices.size(), b.triangles.size());
    if (options_.samples > 0) {
      Print("distances from %zu points per mesh drawn uniformly by area (seed %llu), mm:\n",
            options_.samples, static_cast<unsigned long long>(options_.seed));
    } else {
      Print("distances from the vertices, mm:\n");
    }
    char beyond[32];
    std::snprintf(beyond, sizeof beyond, "> %g mm", beyond_mm_);
    Print("%-8s %9s %8s %8s %8s %8s %8s %10s%s\n", "", "points", "mean", "median", "p95", "rms",
          "max", beyond, outliers ? " outliers" : "");
    PrintText(SummaryRow("A -> B", result.a_to_b, outliers));
    PrintText(SummaryRow("B -> A", result.b_to_a, outliers));
    if (outliers)
      Print("outliers: points farther than %g mm, left out of the figures\n", max_distance_mm_);
    Print("time %.2f s (%d threads)\n", result.seconds, GetNumThreads());
    if (!out_.empty()) Print("wrote %s\nwrote %s\n", ply.c_str(), png.c_str());
    return 0;
  }

 private:
  // PREFIX.ply: A coloured by its distance to B; PREFIX.png: that mesh from the default view
  // (recon/render.h DefaultMeshView) with a captioned colour bar. Both or neither.
  void WriteHeatMap(const TriangleMesh& a, const MeshDistanceResult& result, const fs::path& ply,
                    const fs::path& png) const {
    const double heat_max_m = 1e-3 * heat_max_mm_;
    const TriangleMesh colored = ColorByDistance(a, result.a_vertex_distance_m, heat_max_m);
    Rigid3d pose;
    const PinholeCamera camera = DefaultMeshView(colored, &pose);
    RenderOptions render;
    render.ambient = 0.6;  // shape visible, colours close to the bar's
    const cv::Mat view = RenderMesh(colored, camera, pose, render);
    char top[32];
    std::snprintf(top, sizeof top, "%g mm", heat_max_mm_);
    const cv::Mat bar = ColorBar(view.rows, 16, cv::COLORMAP_INFERNO, top, "0 mm", 64);
    cv::Mat picture;
    cv::hconcat(view, bar, picture);
    picture =
        MakeContactSheet({Tile{picture, Caption(result.a_to_b, picture.cols)}}, 1, picture.rows);
    WritePlyMesh(ply, colored,
                 {"pairdepth mesh-distance: vertex colour = distance to " +
                  fs::path(b_).filename().string() + ", Inferno over 0-" + top});
    try {
      WriteImage(png, picture, force_);
    } catch (...) {
      std::error_code ignored;
      fs::remove(ply, ignored);
      throw;
    }
  }

  // The longest of three captions that fits the picture's width (in MakeContactSheet's
  // caption font: Hershey simplex at a 30th of the caption strip, a 12th of the height).
  std::string Caption(const DistanceSummary& a_to_b, int width) const {
    const std::string a = fs::path(a_).filename().string(), b = fs::path(b_).filename().string();
    char mean[64], median[64];
    std::snprintf(mean, sizeof mean, "mean %.1f mm", 1e3 * a_to_b.mean_m);
    std::snprintf(median, sizeof median, ", median %.1f mm", 1e3 * a_to_b.median_m);
    const std::string candidates[] = {a + " to " + b + ": " + mean + median,
                                      a + " to " + b + ": " + mean, std::string("A to B: ") + mean};
    const double scale = std::max(18, kViewHeight / 12) / 30.0;
    for (const std::string& caption : candidates) {
      int baseline = 0;
      if (cv::getTextSize(caption, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline).width + 8 <=
          width) {
        return caption;
      }
    }
    return candidates[2];
  }

  static constexpr int kViewHeight = 480;  // DefaultMeshView's
  std::string a_, b_, out_;
  bool force_ = false, json_ = false;
  MeshDistanceOptions options_;
  double beyond_mm_ = 10.0, max_distance_mm_ = 0.0, heat_max_mm_ = 44.0;
};

}  // namespace

std::unique_ptr<Command> MakeMeshDistanceCommand() {
  return std::make_unique<MeshDistanceCommand>();
}

}  // namespace pairdepth
