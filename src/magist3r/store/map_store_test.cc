#include "magist3r/store/map_store.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

std::string FreshPath(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("magist3r_store_test_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const auto p = dir / name;
  std::filesystem::remove(p);
  std::filesystem::remove(p.string() + "-wal");
  std::filesystem::remove(p.string() + "-shm");
  return p.string();
}

TEST(MapStore, SubmapsSurviveReopeningInArrivalOrderAndDuplicatesAreRefused) {
  const std::string path = FreshPath("a.db");
  {
    MapStore store(path);
    EXPECT_EQ(store.JournalMode(), "wal");
    store.AddAgent("agent_1");
    store.AddAgent("agent_0");
    store.AddAgent("agent_1");  // again: no second row
    EXPECT_TRUE(store.PutSubmap("agent_1", 0, std::string("one\0zero", 8)));
    EXPECT_TRUE(store.PutSubmap("agent_0", 0, "zero-zero"));
    EXPECT_TRUE(store.PutSubmap("agent_1", 1, "one-one"));
    EXPECT_FALSE(store.PutSubmap("agent_1", 1, "other bytes"));
    store.FinishAgent("agent_0", "stats");
    store.PutPoses("agent_0", 3, 7, "p3");
    store.PutPoses("agent_0", 5, 9, "p5");
  }
  MapStore store(path);
  const std::vector<StoredAgent> agents = store.Agents();
  ASSERT_EQ(agents.size(), 2u);
  EXPECT_EQ(agents[0].name, "agent_1");
  EXPECT_EQ(agents[0].submaps, 2);
  EXPECT_FALSE(agents[0].finished);
  EXPECT_EQ(agents[1].name, "agent_0");
  EXPECT_TRUE(agents[1].finished);
  EXPECT_EQ(agents[1].stats, "stats");
  EXPECT_EQ(store.NumSubmaps("agent_1"), 2);
  EXPECT_EQ(store.TotalSubmaps(), 3);
  std::vector<std::string> seen;
  store.ForEachSubmap([&](const std::string& agent, int id, const std::string& bytes) {
    seen.push_back(agent + "/" + std::to_string(id) + "=" + bytes);
  });
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_EQ(seen[0], "agent_1/0=" + std::string("one\0zero", 8));  // bytes, not text
  EXPECT_EQ(seen[1], "agent_0/0=zero-zero");
  EXPECT_EQ(seen[2], "agent_1/1=one-one");  // the first bytes, not the duplicate's
  std::int64_t version = 0, clock = 0;
  std::string bytes;
  ASSERT_TRUE(store.GetPoses("agent_0", &version, &clock, &bytes));
  EXPECT_EQ(version, 5);
  EXPECT_EQ(clock, 9);
  EXPECT_EQ(bytes, "p5");
  EXPECT_FALSE(store.GetPoses("agent_1", &version, &clock, &bytes));
}

TEST(MapStore, AFileThatIsNoStoreIsNamed) {
  const std::string path = FreshPath("not_a_store.db");
  {
    std::ofstream f(path);
    f << "this is a text file, not a database, and it is long enough to have a header......\n";
  }
  try {
    MapStore store(path);
    FAIL() << "opened a text file as a map store";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--store " + path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not a"), std::string::npos) << e.what();
  }
  const std::string missing_dir = FreshPath("no_such_folder") + "/x.db";
  EXPECT_THROW(MapStore store(missing_dir), Error);
}

}  // namespace
}  // namespace magist3r
