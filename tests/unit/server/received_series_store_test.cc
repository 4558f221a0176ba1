#include "server/core/received_series_store.h"

#include <fstream>

#include <gtest/gtest.h>

#include "server/core/job.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

fs::path Incoming(const ReceivedSeriesStore& store, const std::string& name, const std::string& text) {
  const fs::path p = store.incoming_directory() / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

TEST(ReceivedSeriesStore, AdoptsInstancesAndListsSeriesByStudyAndSeries) {
  testing::TempDir dir("received");
  ReceivedSeriesStore store(dir / "received", 60s);
  ASSERT_TRUE(store.Adopt(Incoming(store, "a", "aaaa"), "1.2.3", "1.2.3.2", "1.2.3.2.1").ok());
  ASSERT_TRUE(store.Adopt(Incoming(store, "b", "bb"), "1.2.3", "1.2.3.2", "1.2.3.2.2").ok());
  ASSERT_TRUE(store.Adopt(Incoming(store, "c", "c"), "1.2.3", "1.2.3.1", "1.2.3.1.1").ok());
  // A resent instance replaces the earlier copy.
  ASSERT_TRUE(store.Adopt(Incoming(store, "d", "dd"), "1.2.3", "1.2.3.1", "1.2.3.1.1").ok());
  EXPECT_TRUE(fs::is_empty(store.incoming_directory()));

  auto listed = store.List(NowMs());
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 2u);
  EXPECT_EQ((*listed)[0].series_instance_uid, "1.2.3.1");
  EXPECT_EQ((*listed)[0].files, 1);
  EXPECT_EQ((*listed)[0].bytes, 2);
  EXPECT_EQ((*listed)[1].series_instance_uid, "1.2.3.2");
  EXPECT_EQ((*listed)[1].study_instance_uid, "1.2.3");
  EXPECT_EQ((*listed)[1].files, 2);
  EXPECT_EQ((*listed)[1].bytes, 6);

  std::vector<fs::path> files;
  auto found = store.Find("1.2.3.2", NowMs(), &files);
  ASSERT_TRUE(found.ok());
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0].filename(), "1.2.3.2.1.dcm");
  EXPECT_EQ(store.Find("9.9", NowMs()).error().code, ApiCode::kNotFound);
  EXPECT_EQ(store.Find("../x", NowMs()).error().code, ApiCode::kInvalidArgument);
}

TEST(ReceivedSeriesStore, ASeriesIsCompleteOnlyAfterTheQuietPeriod) {
  testing::TempDir dir("received");
  ReceivedSeriesStore store(dir / "received", 60s);
  ASSERT_TRUE(store.Adopt(Incoming(store, "a", "a"), "1.1", "1.1.1", "1.1.1.1").ok());
  const ReceivedSeries s = store.List(NowMs())->front();
  EXPECT_GT(s.last_received_ms, 0);
  EXPECT_FALSE(store.List(s.last_received_ms + 59'999)->front().complete);
  EXPECT_TRUE(store.List(s.last_received_ms + 60'000)->front().complete);
  EXPECT_TRUE(store.Find("1.1.1", s.last_received_ms + 60'000)->complete);
}

TEST(ReceivedSeriesStore, RefusesMalformedUidsAndDropsUnacknowledgedLeftovers) {
  testing::TempDir dir("received");
  {
    ReceivedSeriesStore store(dir / "received", 0s);
    for (const std::string& bad : {std::string(), std::string("../etc"), std::string("1.2.x"),
                                   std::string(".1"), std::string("1."), std::string(65, '1')}) {
      const fs::path p = Incoming(store, "x", "x");
      EXPECT_EQ(store.Adopt(p, "1.2", bad, "1.2.3").error().code, ApiCode::kInvalidArgument) << bad;
      EXPECT_EQ(store.Adopt(p, bad, "1.2", "1.2.3").error().code, ApiCode::kInvalidArgument) << bad;
      EXPECT_EQ(store.Adopt(p, "1.2", "1.2.3", bad).error().code, ApiCode::kInvalidArgument) << bad;
    }
    EXPECT_TRUE(store.List(NowMs())->empty());
  }
  // A file left in .incoming (a receive that never got its success status) goes at restart.
  ReceivedSeriesStore reopened(dir / "received", 0s);
  EXPECT_TRUE(fs::is_empty(reopened.incoming_directory()));
}

}  // namespace
}  // namespace fracrecon::server
