#include <atomic>
#include <stdexcept>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"
#include "magist3r/util/progress.h"
#include "magist3r/util/strings.h"
#include "magist3r/util/thread_pool.h"
#include "magist3r/util/timer.h"

namespace magist3r {
namespace {

TEST(Check, RequireThrowsErrorWithMessage) {
  try {
    MAGIST3R_REQUIRE(1 == 2, "option --foo: ", 3, " is out of range");
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "option --foo: 3 is out of range");
  }
  EXPECT_NO_THROW(MAGIST3R_REQUIRE(true, "never"));
}

TEST(CheckDeathTest, CheckAborts) {
  EXPECT_DEATH(MAGIST3R_CHECK(1 + 1 == 3, "arith"), "internal check failed.*arith");
}

TEST(Strings, SplitAndTrim) {
  EXPECT_EQ(Trim("  a b \n"), "a b");
  EXPECT_EQ(SplitWhitespace(" 1  2\t3 ").size(), 3u);
  const auto parts = Split("a,,b", ',');
  ASSERT_EQ(parts.size(), 3u);
  EXPECT_EQ(parts[1], "");
  EXPECT_TRUE(StartsWith("frame000.jpg", "frame"));
  EXPECT_TRUE(EndsWith("frame000.jpg", ".jpg"));
  EXPECT_EQ(ToLower("AbC"), "abc");
}

TEST(Strings, ParseNumbersNameTheirPlace) {
  EXPECT_DOUBLE_EQ(ParseDouble(" 1.5e2 ", "x"), 150.0);
  EXPECT_EQ(ParseInt("-42", "x"), -42);
  try {
    ParseDouble("1.2.3", "traj.txt:7");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("traj.txt:7"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("1.2.3"), std::string::npos);
  }
  EXPECT_THROW(ParseDouble("nan", "x"), Error);
  EXPECT_THROW(ParseInt("12a", "x"), Error);
  EXPECT_THROW(ParseInt("", "x"), Error);
}

TEST(ThreadPool, RunsTasksAndPropagatesExceptions) {
  ThreadPool pool(2);
  auto a = pool.Submit([] { return 21 * 2; });
  auto b = pool.Submit([]() -> int { throw std::runtime_error("boom"); });
  EXPECT_EQ(a.get(), 42);
  EXPECT_THROW(b.get(), std::runtime_error);
}

TEST(ParallelFor, VisitsEveryIndexOnce) {
  std::vector<std::atomic<int>> hits(1000);
  ParallelFor(0, hits.size(), [&](std::size_t i) { hits[i]++; }, 2);
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
  EXPECT_THROW(ParallelFor(0, 100, [](std::size_t i) {
                 if (i == 57) throw Error("bad");
               }),
               Error);
}

TEST(ProgressBar, CountsTicks) {
  ProgressBar bar("test", 10, /*enabled=*/false);
  for (int i = 0; i < 10; ++i) bar.Tick();
  EXPECT_EQ(bar.count(), 10u);
  bar.Finish();
}

TEST(Timer, MemoryIsReported) {
  EXPECT_GT(PeakRssBytes(), 0);
  EXPECT_GE(PeakRssBytes(), CurrentRssBytes());
}

}  // namespace
}  // namespace magist3r
