#include "server/byte_budget_cache.h"

#include <memory>
#include <string>

#include <gtest/gtest.h>

namespace gtgen::server {
namespace {

TEST(ByteBudgetCache, EvictsTheLeastRecentlyUsedUntilWithinTheBudget) {
  ByteBudgetCache<int, std::string> cache(100);
  EXPECT_TRUE(cache.Put(1, "a", 40));
  EXPECT_TRUE(cache.Put(2, "b", 40));
  ASSERT_NE(cache.Get(1), nullptr);  // 1 is now the most recently used
  EXPECT_TRUE(cache.Put(3, "c", 40));  // 120 > 100: 2 goes
  EXPECT_EQ(cache.Get(2), nullptr);
  ASSERT_NE(cache.Get(1), nullptr);
  EXPECT_EQ(*cache.Get(1), "a");
  ASSERT_NE(cache.Get(3), nullptr);
  EXPECT_EQ(cache.bytes(), 80u);
  EXPECT_EQ(cache.size(), 2u);
  EXPECT_EQ(cache.evictions(), 1u);
}

TEST(ByteBudgetCache, AnEntryLargerThanTheBudgetIsNotKept) {
  ByteBudgetCache<int, std::string> cache(100);
  EXPECT_TRUE(cache.Put(1, "a", 60));
  EXPECT_FALSE(cache.Put(2, "huge", 101));
  EXPECT_EQ(cache.Get(2), nullptr);
  EXPECT_NE(cache.Get(1), nullptr);  // the others stay
  EXPECT_EQ(cache.bytes(), 60u);
}

TEST(ByteBudgetCache, ReplacingAnEntryCountsOnlyTheNewBytes) {
  ByteBudgetCache<int, std::string> cache(100);
  EXPECT_TRUE(cache.Put(1, "a", 60));
  EXPECT_TRUE(cache.Put(1, "b", 70));
  EXPECT_EQ(cache.bytes(), 70u);
  EXPECT_EQ(cache.size(), 1u);
  EXPECT_EQ(*cache.Get(1), "b");
  cache.Erase(1);
  EXPECT_EQ(cache.bytes(), 0u);
  EXPECT_EQ(cache.Get(1), nullptr);
}

TEST(ByteBudgetCache, AnEvictedSharedValueStaysAliveForItsHolder) {
  ByteBudgetCache<int, std::shared_ptr<const std::string>> cache(10);
  cache.Put(1, std::make_shared<const std::string>("kept"), 10);
  std::shared_ptr<const std::string> held = *cache.Get(1);
  cache.Put(2, std::make_shared<const std::string>("new"), 10);
  EXPECT_EQ(cache.Get(1), nullptr);
  EXPECT_EQ(*held, "kept");
}

}  // namespace
}  // namespace gtgen::server
