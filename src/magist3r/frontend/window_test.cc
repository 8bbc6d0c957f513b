#include <gtest/gtest.h>

#include "magist3r/frontend/window.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

TEST(PlanWindows, StrideSizeOverlap) {
  WindowOptions o;  // s=5, m=10, o=1
  const auto w = PlanWindows(100, o);  // taken: 0,5,...,95 (20 frames)
  ASSERT_EQ(w.size(), 3u);             // [0..9], [9..18], [18..19]
  EXPECT_EQ(w[0].frames.front(), 0);
  EXPECT_EQ(w[0].frames.size(), 10u);
  EXPECT_EQ(w[1].frames.front(), w[0].frames.back());
  EXPECT_EQ(w[1].shared_with_previous, 1);
  EXPECT_EQ(w[0].keyframe, 5);
  // The short last window is kept, not dropped.
  EXPECT_EQ(w[2].frames.size(), 2u);
  EXPECT_EQ(w[2].frames.back(), 95);
}

TEST(PlanWindows, EveryTakenFrameIsCovered) {
  for (int n : {1, 2, 9, 10, 11, 57}) {
    for (int overlap : {1, 3}) {
      WindowOptions o;
      o.frame_stride = 1;
      o.window_size = 5;
      o.overlap = overlap;
      const auto w = PlanWindows(n, o);
      std::vector<int> seen(n, 0);
      for (const auto& win : w)
        for (int f : win.frames) seen[f] = 1;
      for (int f = 0; f < n; ++f) EXPECT_EQ(seen[f], 1) << "n=" << n << " frame " << f;
      for (std::size_t i = 1; i < w.size(); ++i)
        EXPECT_GT(static_cast<int>(w[i].frames.size()), overlap);
    }
  }
}

TEST(PlanWindows, BadOptionsNameTheOption) {
  WindowOptions o;
  o.overlap = 10;
  try {
    o.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("overlap"), std::string::npos);
  }
  o = WindowOptions();
  o.frame_stride = 0;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace magist3r
