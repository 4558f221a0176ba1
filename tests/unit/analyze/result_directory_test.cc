#include "engine/analyze/result_directory.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "engine/core/mesh_primitives.h"
#include "engine/io/mesh_io.h"
#include "tests/unit/analyze/synthetic_case.h"

namespace fracrecon::analyze {
namespace {

namespace fs = std::filesystem;

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::path(FRACRECON_BINARY_DIR) / "test_tmp" / name;
  fs::remove_all(dir);
  return dir;
}

TEST(ResultDirectory, WritesAResultThatReadsBackWithItsFiles) {
  auto c = testing::MakeSyntheticCase();
  c->solve.template_result.mesh = MakeBox({0, 0, 0}, {40, 20, 60});
  auto r = Analyze(c->input);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const fs::path out = FreshDir("analyze_result_directory");
  const Status s = WriteResultDirectory(c->input, *r, out, {.title = "synthetic"});
  ASSERT_TRUE(s.ok()) << s.error().ToString();

  // The contract's reader checks that every surface path exists.
  auto back = io::ReadResult(out / "result.json", {.check_files = true});
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(back->fragments.size(), 4u);
  EXPECT_TRUE(fs::exists(out / "template.stl"));
  EXPECT_TRUE(fs::exists(out / "report.html"));

  // The reduced surface is the fractured one moved by the transform.
  auto fractured = io::ReadStl(out / "fragments" / "F2.stl", {.merge_tolerance = 1e-4});
  auto reduced = io::ReadStl(out / "reduced" / "F2.stl", {.merge_tolerance = 1e-4});
  ASSERT_TRUE(fractured.ok() && reduced.ok());
  const Eigen::Vector3d expected = c->placed_transform.Apply(VolumeCentroid(*fractured));
  EXPECT_LT((VolumeCentroid(*reduced) - expected).norm(), 1e-3);  // STL stores float
}

TEST(ResultDirectory, NeedsAMeshForEveryFragment) {
  auto c = testing::MakeSyntheticCase();
  auto r = Analyze(c->input);
  ASSERT_TRUE(r.ok());
  c->input.fragments.pop_back();
  EXPECT_FALSE(WriteResultDirectory(c->input, *r, FreshDir("analyze_result_directory_missing")).ok());
}

}  // namespace
}  // namespace fracrecon::analyze
