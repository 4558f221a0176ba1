#include "engine/analyze/report.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "engine/analyze/report_pictures.h"
#include "engine/core/mesh_primitives.h"
#include "tests/unit/analyze/synthetic_case.h"

namespace fracrecon::analyze {
namespace {

using testing::MakeSyntheticCase;

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size())) ++n;
  return n;
}

// Pixels where one channel clearly dominates the other two.
int Dominant(const RgbImage& image, int channel) {
  int n = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const Rgb c = image.At(x, y);
      const int v = c[static_cast<size_t>(channel)];
      const int o1 = c[static_cast<size_t>((channel + 1) % 3)],
                o2 = c[static_cast<size_t>((channel + 2) % 3)];
      n += v > o1 + 40 && v > o2 + 40;
    }
  }
  return n;
}

int NonWhite(const RgbImage& image) {
  int n = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) n += image.At(x, y) != Rgb{255, 255, 255};
  }
  return n;
}

struct Fixture {
  std::unique_ptr<testing::SyntheticCase> c = MakeSyntheticCase();
  io::ReconstructionResult result;
  ReportInput report;
  Fixture() {
    auto r = Analyze(c->input);
    EXPECT_TRUE(r.ok()) << r.error().ToString();
    result = std::move(r).value();
    report = MakeReportInput(c->input, result, "Synthetic <case>");
    report.image_size_px = 96;
  }
};

TEST(Report, AnAmbiguousFragmentsWarningSaysItsCandidatePosesAreKept) {
  Fixture fx;
  const std::string plain = *FormatReportHtml(fx.report);
  EXPECT_NE(plain.find("F3 could not be placed"), std::string::npos);
  EXPECT_EQ(plain.find("candidate poses"), std::string::npos);
  const size_t rows_without = RenderPictures(fx.report)->rows.size();
  for (auto& f : fx.c->solve.fragments) {
    if (f.id == "F3") {
      f.candidate_transforms = {
          RigidTransform::Identity(),
          RigidTransform::FromAxisAngle(Eigen::Vector3d::UnitZ(), 0.0, Eigen::Vector3d(0, 0, 8))};
    }
  }
  ReportInput report = MakeReportInput(fx.c->input, fx.result, "Synthetic <case>");
  report.image_size_px = 96;
  const std::string h = *FormatReportHtml(report);
  EXPECT_NE(h.find("Its 2 candidate poses are kept in solve.json (candidate_transforms, numbered 1..2)"),
            std::string::npos);
  // One picture row per candidate, each drawing F3 where that pose puts it.
  EXPECT_NE(h.find("F3, candidate pose 1 of 2"), std::string::npos);
  EXPECT_NE(h.find("F3, candidate pose 2 of 2"), std::string::npos);
  const auto pictures = RenderPictures(report);
  ASSERT_TRUE(pictures.ok());
  ASSERT_EQ(pictures->rows.size(), rows_without + 2);
  const PictureRow& first = pictures->rows[rows_without];
  const PictureRow& second = pictures->rows[rows_without + 1];
  EXPECT_GT(NonWhite(first.images[0]), 0);
  EXPECT_NE(first.images[0].rgb, second.images[0].rgb) << "the second pose lifts F3 by 8 mm";
}

TEST(Report, HasTheSummaryTableRowsAndWarnings) {
  Fixture fx;
  auto html = FormatReportHtml(fx.report);
  ASSERT_TRUE(html.ok()) << html.error().ToString();
  const std::string& h = *html;
  EXPECT_EQ(h.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(h.find("Synthetic &lt;case&gt;"), std::string::npos) << "title escaped";
  for (const std::string id : {"F1", "F2", "F3", "F4"}) {
    EXPECT_EQ(Count(h, "<tr id=\"fragment-" + id + "\""), 1) << id;
  }
  EXPECT_NE(h.find("id=\"summary\""), std::string::npos);
  EXPECT_NE(h.find("Total fracture area"), std::string::npos);
  EXPECT_NE(h.find("1000.0 mm&sup2;"), std::string::npos);  // the three boxes' ±x faces
  EXPECT_NE(h.find("Global alignment error"), std::string::npos);
  EXPECT_NE(h.find("Template registration residual"), std::string::npos);
  // F2's measures in its row.
  const size_t row = h.find("<tr id=\"fragment-F2\"");
  const std::string f2 = h.substr(row, h.find("</tr>", row) - row);
  char displacement[32];
  std::snprintf(displacement, sizeof displacement, "%.2f", fx.result.fragments[1].displacement_mm);
  EXPECT_NE(f2.find(displacement), std::string::npos) << f2;
  EXPECT_NE(f2.find("<td>30.0</td>"), std::string::npos) << "angular dislocation and rotation";
  EXPECT_NE(f2.find("50 / 40 / 10"), std::string::npos);
  // The base: no motion by definition; the fibula: no classes, so no class areas.
  const size_t row1 = h.find("<tr id=\"fragment-F1\"");
  EXPECT_NE(h.substr(row1, h.find("</tr>", row1) - row1).find("<td>0.00</td>"), std::string::npos);
  const size_t row4 = h.find("<tr id=\"fragment-F4\"");
  const std::string f4 = h.substr(row4, h.find("</tr>", row4) - row4);
  EXPECT_EQ(Count(f4, "<td>&ndash;</td>"), 9) << f4;  // 3 class areas, %, 3 motions, error, points
  // The unplaced fragment's reason, escaped, in its row and in the warnings.
  const size_t row3 = h.find("<tr id=\"fragment-F3\"");
  EXPECT_NE(h.substr(row3, h.find("</tr>", row3) - row3).find("stage 2 &lt;4γ&gt;"), std::string::npos);
  EXPECT_NE(h.find("id=\"warnings\""), std::string::npos);
  EXPECT_NE(h.find("F3 could not be placed"), std::string::npos);
  EXPECT_NE(h.find("F4 (fibula) is outside the tibial puzzle"), std::string::npos);
  EXPECT_EQ(h.find("<4γ>"), std::string::npos);
  // Timings, including the ones Analyze added.
  EXPECT_NE(h.find("<th>segment</th>"), std::string::npos);
  EXPECT_NE(h.find("<th>analyze</th>"), std::string::npos);
}

TEST(Report, IsSelfContained) {
  Fixture fx;
  auto html = FormatReportHtml(fx.report);
  ASSERT_TRUE(html.ok()) << html.error().ToString();
  const std::string& h = *html;
  EXPECT_EQ(h.find("http://"), std::string::npos);
  EXPECT_EQ(h.find("https://"), std::string::npos);
  EXPECT_EQ(h.find("<script"), std::string::npos);
  EXPECT_EQ(h.find("<link"), std::string::npos);
  EXPECT_EQ(h.find("url("), std::string::npos);
  // Every src is an embedded PNG: 4 picture rows x 3 views (no template mesh here).
  const int sources = Count(h, "src=\"");
  EXPECT_EQ(sources, 12);
  EXPECT_EQ(Count(h, "<img width=\"96\" height=\"96\" alt=\""), 12);
  EXPECT_EQ(Count(h, "src=\"data:image/png;base64,iVBORw0KGgo"), sources);
  // Histograms as inline SVG for the base and the placed fragment only.
  EXPECT_EQ(Count(h, "<svg "), 2);
  EXPECT_NE(h.find("id=\"histogram-F1\""), std::string::npos);
  EXPECT_NE(h.find("id=\"histogram-F2\""), std::string::npos);
  EXPECT_EQ(h.find("id=\"histogram-F3\""), std::string::npos);
}

TEST(Report, PicturesShowFragmentsAndClassColours) {
  Fixture fx;
  auto pictures = RenderPictures(fx.report);
  ASSERT_TRUE(pictures.ok()) << pictures.error().ToString();
  ASSERT_EQ(pictures->views.size(), 3u);
  EXPECT_EQ(pictures->views[0], "anterior");
  EXPECT_EQ(pictures->views[1], "medial");  // a fibula tells which side is medial
  EXPECT_EQ(pictures->views[2], "inferior");
  ASSERT_EQ(pictures->rows.size(), 4u);
  for (const PictureRow& row : pictures->rows) {
    ASSERT_EQ(row.images.size(), 3u);
    for (const RgbImage& image : row.images) {
      EXPECT_EQ(image.width, 96);
      EXPECT_GT(NonWhite(image), 200) << row.caption;
    }
  }
  // The anterior view sees the -y (articular, blue) faces; the medial view
  // (from +x, away from the fibula at -x) the +x (fracture, green) faces.
  const PictureRow& classes = pictures->rows[2];
  EXPECT_GT(Dominant(classes.images[0], 2), 100);
  EXPECT_EQ(Dominant(classes.images[0], 1), 0);
  EXPECT_GT(Dominant(classes.images[1], 1), 100);
  // F3 is unplaced: shown before, left out after (a note says so).
  bool noted = false;
  for (const std::string& n : pictures->notes) noted |= n.find("F3 is unplaced") != std::string::npos;
  EXPECT_TRUE(noted);
  EXPECT_NE(pictures->rows[0].images[0].rgb, pictures->rows[1].images[0].rgb) << "reduction moves F2";
}

TEST(Report, TemplateAddsARowOfPictures) {
  Fixture fx;
  fx.c->solve.template_result.mesh = MakeBox({0, 0, 0}, {40, 20, 60});
  fx.report = MakeReportInput(fx.c->input, fx.result, "with template");
  fx.report.image_size_px = 64;
  auto html = FormatReportHtml(fx.report);
  ASSERT_TRUE(html.ok()) << html.error().ToString();
  EXPECT_EQ(Count(*html, "src=\"data:image/png;base64,"), 15);
}

TEST(Report, WarnsOfAnAmbiguousTemplatePose) {
  Fixture fx;
  auto plain = FormatReportHtml(fx.report);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->find("template pose on the base fragment is ambiguous"), std::string::npos);
  fx.c->solve.template_result.ambiguity_note =
      "a descriptors pose 35.7 mm away fits the distal base about as well";
  fx.report = MakeReportInput(fx.c->input, fx.result, "ambiguous template");
  auto html = FormatReportHtml(fx.report);
  ASSERT_TRUE(html.ok()) << html.error().ToString();
  EXPECT_NE(html->find("template pose on the base fragment is ambiguous (a descriptors pose 35.7 mm away"),
            std::string::npos);
}

TEST(Report, IsDeterministic) {
  Fixture fx;
  auto a = FormatReportHtml(fx.report);
  auto b = FormatReportHtml(fx.report);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

TEST(Report, RejectsSurfacesNotInTheResult) {
  Fixture fx;
  const Mesh box = MakeBox({0, 0, 0}, {1, 1, 1});
  fx.report.meshes.push_back({"F99", &box, {}});
  EXPECT_FALSE(FormatReportHtml(fx.report).ok());
  Fixture fy;
  fy.report.meshes[0].face_class.pop_back();
  EXPECT_FALSE(FormatReportHtml(fy.report).ok());
  ReportInput empty;
  EXPECT_FALSE(FormatReportHtml(empty).ok());
}

TEST(Report, WriteReportWritesThePage) {
  Fixture fx;
  const std::filesystem::path dir =
      std::filesystem::path(FRACRECON_BINARY_DIR) / "test_tmp" / "analyze_report_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = dir / "report.html";
  const Status s = WriteReport(fx.report, path);
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  auto html = FormatReportHtml(fx.report);
  ASSERT_TRUE(html.ok());
  EXPECT_EQ(text.str(), *html);
  EXPECT_FALSE(std::filesystem::exists(dir / "report.html.tmp"));
  EXPECT_FALSE(WriteReport(fx.report, dir / "missing-dir" / "report.html").ok());
}

}  // namespace
}  // namespace fracrecon::analyze
