// pipeline::CandidatePose: a person's pick among the poses an earlier run
// kept for a fragment it refused as ambiguous (solve.json
// candidate_transforms), and the errors that name what is wrong.
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "engine/pipeline/reconstruct.h"
#include "tests/test_support.h"

namespace fracrecon::pipeline {
namespace {

// A solve.json with F2 placed (no candidates) and F3 refused between two poses.
void WriteSolveJson(const std::filesystem::path& dir, const std::string& schema = "fracrecon.solve/v1") {
  std::ofstream(dir / "solve.json") << R"({"schema": ")" << schema << R"(",
    "fragments": [
      {"id": "F2", "status": "placed",
       "transform": [[1,0,0,5],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"id": "F3", "status": "unplaced", "why_unplaced": "ambiguous",
       "transform": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]],
       "candidate_transforms": [[[1,0,0,1],[0,1,0,2],[0,0,1,3],[0,0,0,1]],
                                [[0,-1,0,4],[1,0,0,5],[0,0,1,6],[0,0,0,1]]]}]})";
}

TEST(CandidatePose, GivesTheNumberedCandidateOfTheFragment) {
  testing::TempDir dir("candidates");
  WriteSolveJson(dir.path());
  const auto first = CandidatePose(dir.path(), "F3", 1);
  ASSERT_TRUE(first.ok()) << first.error().ToString();
  EXPECT_TRUE(first->translation.isApprox(Eigen::Vector3d(1, 2, 3)));
  const auto second = CandidatePose(dir.path(), "F3", 2);
  ASSERT_TRUE(second.ok()) << second.error().ToString();
  EXPECT_TRUE(second->translation.isApprox(Eigen::Vector3d(4, 5, 6)));
  EXPECT_TRUE(second->Apply(Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(4, 6, 6)));
}

TEST(CandidatePose, RefusesWhatTheRunDidNotKeepAndSaysWhy) {
  testing::TempDir dir("candidates");
  WriteSolveJson(dir.path());
  const auto beyond = CandidatePose(dir.path(), "F3", 3);
  ASSERT_FALSE(beyond.ok());
  EXPECT_EQ(beyond.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(beyond.error().message.find("F3 kept 2 candidate pose(s); candidate 3 asked, 1..2 expected"),
            std::string::npos)
      << beyond.error().message;
  EXPECT_EQ(CandidatePose(dir.path(), "F3", 0).error().code, ErrorCode::kInvalidArgument);
  const auto placed = CandidatePose(dir.path(), "F2", 1);
  ASSERT_FALSE(placed.ok());
  EXPECT_NE(placed.error().message.find("only a fragment refused as ambiguous keeps any"), std::string::npos)
      << placed.error().message;
  EXPECT_EQ(CandidatePose(dir.path(), "F9", 1).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(CandidatePose(dir.path() / "absent", "F3", 1).error().code, ErrorCode::kNotFound);
  WriteSolveJson(dir.path(), "fracrecon.result/v1");
  const auto wrong = CandidatePose(dir.path(), "F3", 1);
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.error().code, ErrorCode::kFormat);
  EXPECT_NE(wrong.error().message.find("solve.json: not a fracrecon.solve/v1 document"), std::string::npos);
}

}  // namespace
}  // namespace fracrecon::pipeline
