// A least-recently-used cache bounded by the bytes of its entries, as their
// owner counts them (the coordinator's job contexts and gain tables). Put
// evicts the least recently used entries until the total is within the
// budget; an entry larger than the whole budget is not kept. Values are
// shared_ptr, so an evicted entry stays alive for callers that hold it.
// Not thread-safe: the owner serializes calls.
#ifndef GTGEN_SERVER_BYTE_BUDGET_CACHE_H_
#define GTGEN_SERVER_BYTE_BUDGET_CACHE_H_

#include <cstddef>
#include <cstdint>
#include <iterator>
#include <list>
#include <map>
#include <utility>

namespace gtgen::server {

template <typename Key, typename Value>
class ByteBudgetCache {
 public:
  explicit ByteBudgetCache(size_t budget_bytes) : budget_(budget_bytes) {}

  // The entry, now the most recently used; nullptr if absent.
  const Value* Get(const Key& key) {
    auto it = index_.find(key);
    if (it == index_.end()) return nullptr;
    order_.splice(order_.begin(), order_, it->second);
    return &it->second->value;
  }
  // Inserts or replaces; then evicts from the least recently used end until
  // bytes() <= budget. Returns false (and keeps nothing) if `bytes` alone
  // exceeds the budget.
  bool Put(const Key& key, Value value, size_t bytes) {
    Erase(key);
    if (bytes > budget_) return false;
    order_.push_front(Entry{key, std::move(value), bytes});
    index_[key] = order_.begin();
    bytes_ += bytes;
    while (bytes_ > budget_) {
      const Entry& last = order_.back();
      bytes_ -= last.bytes;
      index_.erase(last.key);
      order_.pop_back();
      ++evictions_;
    }
    return true;
  }
  void Erase(const Key& key) {
    auto it = index_.find(key);
    if (it == index_.end()) return;
    bytes_ -= it->second->bytes;
    order_.erase(it->second);
    index_.erase(it);
  }

  size_t bytes() const { return bytes_; }
  size_t size() const { return index_.size(); }
  size_t budget() const { return budget_; }
  uint64_t evictions() const { return evictions_; }

 private:
  struct Entry {
    Key key;
    Value value;
    size_t bytes;
  };
  size_t budget_;
  size_t bytes_ = 0;
  uint64_t evictions_ = 0;
  std::list<Entry> order_;  // most recently used first
  std::map<Key, typename std::list<Entry>::iterator> index_;
};

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_BYTE_BUDGET_CACHE_H_
