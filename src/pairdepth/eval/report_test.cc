#include "pairdepth/eval/report.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pairdepth/eval/methods.h"
#include "pairdepth/eval/test_dataset.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

class ReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    manifest_ = testing_dataset::WriteTestDataset(dir_.path());
    raw_ = MakeRawMethod();
    FilterParams params;
    params.bf.sigma_color_m = 0.05;
    bf_ = MakeFilterMethod(params);
    EvaluateOptions options;
    options.progress = false;
    options.visual_frames = 2;
    result_ = Evaluate(dir_.path(), manifest_, {Fold::kTest}, {raw_.get(), bf_.get()}, options);
  }
  ScopedTempDir dir_;
  DatasetManifest manifest_;
  std::unique_ptr<DepthMethod> raw_, bf_;
  EvaluationResult result_;
};

TEST_F(ReportTest, HeadlineIsTheSamePixelTableThenAllTargetPixels) {
  const std::string md = MarkdownTables(result_);
  // First the same pixels (where the LQ measured), then every target pixel of the mask.
  const size_t same = md.find("On the pixels the LQ measured");
  const size_t all = md.find("On all target pixels in the mask, hole filling included");
  ASSERT_NE(same, std::string::npos) << md;
  ASSERT_NE(all, std::string::npos) << md;
  EXPECT_LT(same, all);
  EXPECT_TRUE(Contains(md,
                       "| method | RMSE (mm) | × raw | MAE (mm) | median (mm) | 0–10 mm | "
                       "10–20 mm | ≥ 20 mm | gross errors | flicker (mm) | frames | pixels |"))
      << md;
  // raw: 12 mm everywhere on its 330 pixels a frame, no gross error, flickering by 24 mm.
  EXPECT_TRUE(Contains(md,
                       "| raw | 12.00 | 1.000 | 12.00 | 12.00 | 0.0 % | 100.0 % | 0.0 % | "
                       "0.00 % | 24.00 | 5 | 1650 |"))
      << md;
  EXPECT_TRUE(Contains(md,
                       "| method | RMSE (mm) | × raw | MAE (mm) | median (mm) | gross errors | "
                       "coverage | flicker (mm) | frames |"))
      << md;
  EXPECT_TRUE(Contains(md, "| raw | 12.00 | 1.000 | 12.00 | 12.00 | 0.00 % | 0.957 | 24.00 | 5 |"))
      << md;
  EXPECT_TRUE(Contains(md, "| bf | ")) << md;
  EXPECT_TRUE(Contains(md, "| 1.0–1.5 m | 12.0, 0.00 % (825 px) |")) << md;
  EXPECT_TRUE(result_.warnings.empty());
}

TEST_F(ReportTest, WritesSelfContainedFilesAndRefusesToOverwrite) {
  ScopedTempDir out;
  WriteTestFile(out / "model/training_log.csv",
                "epoch,step,train_l1_m,val_rmse_mm,val_mae_mm,lr\n0,1,0.03,40,30,0.001\n"
                "1,2,0.02,35,25,0.001\n");
  ReportOptions options;
  options.model_dirs = {out / "model"};
  options.run = Json{{"dataset", "somewhere"}};
  const std::filesystem::path report = out / "report";
  WriteReport(result_, options, report, false);
  for (const char* name : {"report.json", "report.md", "report.html", "per_frame.csv"}) {
    EXPECT_TRUE(std::filesystem::is_regular_file(report / name)) << name;
  }
  const Json json = ReadJsonFile(report / "report.json");
  EXPECT_EQ(json["format"], "pairdepth-eval-report");
  EXPECT_EQ(json["split"], "Ptest");
  ASSERT_EQ(json["methods"].size(), 2u);
  EXPECT_EQ(json["methods"][0]["name"], "raw");
  EXPECT_NEAR(json["methods"][0]["metrics"]["rmse_mm"].get<double>(), 12.0, 1e-3);
  EXPECT_LT(json["methods"][1]["ratio_to_raw"].get<double>(), 0.5);
  EXPECT_NEAR(json["methods"][0]["common_rmse_mm"].get<double>(), 12.0, 1e-3);
  EXPECT_EQ(json["methods"][0]["common_frames"].get<size_t>(), 5u);
  EXPECT_EQ(json["run"]["dataset"], "somewhere");
  EXPECT_TRUE(json["definitions"].contains("flicker (mm)"));
  EXPECT_TRUE(json["definitions"].contains("gross errors"));
  EXPECT_NEAR(json["methods"][0]["same_pixels"]["rmse_mm"].get<double>(), 12.0, 1e-3);
  EXPECT_EQ(json["methods"][0]["same_pixels"]["gross_share"].get<double>(), 0.0);
  EXPECT_NEAR(json["reference_without_lq_share"].get<double>(), 15.0 / 345.0, 1e-9);
  EXPECT_TRUE(json["warnings"].empty());

  const std::string html = ReadTextFile(report / "report.html");
  EXPECT_FALSE(Contains(html, "http:") || Contains(html, "https:")) << "external reference";
  EXPECT_FALSE(Contains(html, "src=\"/") || Contains(html, "src=\"."));
  // 2 frames × (colour, 2 methods, target, depth bar, mask, 2 errors, target colour) + 1
  // curve.
  size_t images = 0;
  for (size_t at = html.find("data:image/png;base64,"); at != std::string::npos;
       at = html.find("data:image/png;base64,", at + 1)) {
    ++images;
  }
  EXPECT_EQ(images, 2u * 9u + 1u);
  EXPECT_TRUE(Contains(html, "Training curves"));
  // What a person reads first: the verdict sentence, then the chart, then the tables; the
  // run settings last, collapsed, as key/value tables rather than a JSON blob.
  const size_t verdict = html.find("<p class=\"verdict\"");
  const size_t chart = html.find("<svg class=\"chart\"");
  const size_t table = html.find("<table");
  const size_t details = html.find("<details><summary>Run settings");
  ASSERT_NE(verdict, std::string::npos);
  ASSERT_NE(chart, std::string::npos);
  ASSERT_NE(details, std::string::npos);
  EXPECT_LT(verdict, chart);
  EXPECT_LT(chart, table);
  EXPECT_GT(details, html.find("Training curves"));
  const std::string sentence = html.substr(verdict, html.find("</p>", verdict) - verdict);
  EXPECT_TRUE(Contains(sentence, "× raw")) << sentence;
  EXPECT_TRUE(Contains(sentence, "Ptest")) << sentence;
  EXPECT_TRUE(Contains(sentence, "5 frames")) << sentence;
  EXPECT_TRUE(Contains(html, "<th>dataset</th><td>somewhere</td>"));
  EXPECT_FALSE(Contains(html, "{&quot;")) << "a JSON blob in the page";
  EXPECT_TRUE(Contains(html, "the paper&#39;s") || Contains(html, "the paper's"));
  const std::string csv = ReadTextFile(report / "per_frame.csv");
  EXPECT_TRUE(Contains(csv, "b,4,4,raw,345,330,0.9565,12.000,12.000,12.000\n")) << csv;

  EXPECT_TRUE(Contains(InputErrorMessage([&] { WriteReport(result_, options, report, false); }),
                       "already exists; pass --force"));
  options.model_dirs.clear();
  WriteReport(result_, options, report, true);
  EXPECT_FALSE(Contains(ReadTextFile(report / "report.html"), "Training curves"));
  options.model_dirs = {out / "nope"};
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }),
                       "training_log.csv: file does not exist"));
}

// A later stage's section (the demo's reconstructions) goes before the collapsed details,
// and the page stays one file; a page without the marker is refused by name.
TEST_F(ReportTest, AddReportSectionInsertsBeforeTheDetails) {
  ScopedTempDir out;
  WriteReport(result_, ReportOptions(), out / "report", false);
  AddReportSection(out / "report", "<h2>Reconstruction</h2>\n<p>meshes</p>\n");
  const std::string html = ReadTextFile(out / "report" / "report.html");
  const size_t section = html.find("<h2>Reconstruction</h2>");
  ASSERT_NE(section, std::string::npos);
  EXPECT_LT(section, html.find("<details><summary>Run settings"));
  EXPECT_GT(section, html.find("<h2>Frames</h2>"));
  AddReportSection(out / "report", "<h2>Second</h2>\n");
  const std::string twice = ReadTextFile(out / "report" / "report.html");
  EXPECT_LT(twice.find("<h2>Reconstruction</h2>"), twice.find("<h2>Second</h2>"));
  WriteTestFile(out / "old" / "report.html", "<html><body><h1>old</h1></body></html>");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { AddReportSection(out / "old", "<h2>x</h2>"); }),
                       "report.html: no place for another section"));
}

}  // namespace
}  // namespace pairdepth
