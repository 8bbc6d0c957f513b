#include "magist3r/loop/orb_vocabulary.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

static_assert(std::endian::native == std::endian::little, "the vocabulary format is little endian");

constexpr char kMagic[8] = {'M', '3', 'R', 'O', 'R', 'B', 'V', 'C'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint32_t kNoParent = 0xFFFFFFFFu;
constexpr std::size_t kHeaderBytes = 8 + 4 * 5 + 8;
constexpr std::size_t kNodeBytes = 4 + 4 + 4 + 32;

std::uint64_t Fnv1a(const std::uint8_t* data, std::size_t n) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= data[i];
    h *= 1099511628211ull;
  }
  return h;
}

template <typename T>
void Put(std::vector<std::uint8_t>& buf, const T& v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  buf.insert(buf.end(), p, p + sizeof(T));
}

template <typename T>
T Get(const std::vector<std::uint8_t>& buf, std::size_t& pos) {
  T v;
  std::memcpy(&v, buf.data() + pos, sizeof(T));
  pos += sizeof(T);
  return v;
}

// Bitwise majority of the descriptors `members` (indices into `all`).
OrbDescriptor Majority(const std::vector<OrbDescriptor>& all, const std::vector<std::uint32_t>& members) {
  int counts[256] = {};
  for (std::uint32_t m : members) {
    const OrbDescriptor& d = all[m];
    for (int w = 0; w < 4; ++w) {
      std::uint64_t bits = d[w];
      while (bits) {
        counts[w * 64 + std::countr_zero(bits)]++;
        bits &= bits - 1;
      }
    }
  }
  OrbDescriptor out{};
  const int n = static_cast<int>(members.size());
  for (int b = 0; b < 256; ++b)
    if (2 * counts[b] > n) out[b / 64] |= std::uint64_t{1} << (b % 64);
  return out;
}

struct Trainer {
  const std::vector<OrbDescriptor>& all;
  const VocabularyOptions& options;
  std::mt19937_64 rng;

  // k-means++ seeding under the Hamming distance (D^2 sampling).
  std::vector<OrbDescriptor> Seed(const std::vector<std::uint32_t>& members, int k) {
    std::vector<OrbDescriptor> centres;
    std::uniform_int_distribution<std::size_t> first(0, members.size() - 1);
    centres.push_back(all[members[first(rng)]]);
    std::vector<double> d2(members.size());
    for (std::size_t i = 0; i < members.size(); ++i) {
      const double d = HammingDistance(all[members[i]], centres[0]);
      d2[i] = d * d;
    }
    while (static_cast<int>(centres.size()) < k) {
      double total = 0;
      for (double v : d2) total += v;
      if (total <= 0) break;  // all remaining descriptors coincide with a centre
      std::uniform_real_distribution<double> pick(0, total);
      double r = pick(rng);
      std::size_t chosen = members.size() - 1;
      for (std::size_t i = 0; i < members.size(); ++i) {
        r -= d2[i];
        if (r <= 0) {
          chosen = i;
          break;
        }
      }
      centres.push_back(all[members[chosen]]);
      for (std::size_t i = 0; i < members.size(); ++i) {
        const double d = HammingDistance(all[members[i]], centres.back());
        d2[i] = std::min(d2[i], d * d);
      }
    }
    return centres;
  }

  // Clusters `members` into at most k groups (k-majority).
  std::vector<std::pair<OrbDescriptor, std::vector<std::uint32_t>>> Cluster(
      const std::vector<std::uint32_t>& members) {
    const int k = options.branching;
    std::vector<OrbDescriptor> centres = Seed(members, k);
    std::vector<int> assign(members.size(), -1);
    std::vector<std::vector<std::uint32_t>> groups;
    for (int it = 0; it < options.max_iterations; ++it) {
      bool changed = false;
      for (std::size_t i = 0; i < members.size(); ++i) {
        int best = 0, best_d = std::numeric_limits<int>::max();
        for (int c = 0; c < static_cast<int>(centres.size()); ++c) {
          const int d = HammingDistance(all[members[i]], centres[c]);
          if (d < best_d) {
            best_d = d;
            best = c;
          }
        }
        if (assign[i] != best) {
          assign[i] = best;
          changed = true;
        }
      }
      groups.assign(centres.size(), {});
      for (std::size_t i = 0; i < members.size(); ++i) groups[assign[i]].push_back(members[i]);
      if (!changed && it > 0) break;
      for (std::size_t c = 0; c < centres.size(); ++c)
        if (!groups[c].empty()) centres[c] = Majority(all, groups[c]);
    }
    std::vector<std::pair<OrbDescriptor, std::vector<std::uint32_t>>> out;
    for (std::size_t c = 0; c < centres.size(); ++c)
      if (!groups[c].empty()) out.emplace_back(centres[c], std::move(groups[c]));
    return out;
  }
};

}  // namespace

void VocabularyOptions::Check() const {
  MAGIST3R_REQUIRE(branching >= 2 && branching <= 256,
                   "--k must be in [2, 256], got ", branching);
  MAGIST3R_REQUIRE(levels >= 1 && levels <= 8, "--levels must be in [1, 8], got ",
                   levels);
  MAGIST3R_REQUIRE(std::pow(static_cast<double>(branching), levels) <= 1e7,
                   "VocabularyOptions: branching^levels = ", branching, "^", levels,
                   " exceeds 10^7 words");
  MAGIST3R_REQUIRE(max_iterations >= 1, "--iterations must be >= 1, got ",
                   max_iterations);
}

OrbVocabulary OrbVocabulary::Train(const std::vector<std::vector<OrbDescriptor>>& images,
                                   const VocabularyOptions& options) {
  options.Check();
  std::vector<OrbDescriptor> all;
  std::vector<std::uint32_t> image_of;
  for (std::size_t i = 0; i < images.size(); ++i)
    for (const auto& d : images[i]) {
      all.push_back(d);
      image_of.push_back(static_cast<std::uint32_t>(i));
    }
  MAGIST3R_REQUIRE(!all.empty(), "cannot train an ORB vocabulary: the ", images.size(),
                   " training images have no ORB features");
  OrbVocabulary voc;
  voc.branching_ = options.branching;
  voc.levels_ = options.levels;
  voc.num_training_images_ = images.size();
  voc.nodes_.push_back(Node{});

  Trainer trainer{all, options, std::mt19937_64(options.seed)};
  // Depth-first, so that every parent precedes its children in nodes_.
  struct Task {
    std::uint32_t node;
    int level;
    std::vector<std::uint32_t> members;
  };
  std::vector<Task> stack;
  {
    std::vector<std::uint32_t> members(all.size());
    for (std::size_t i = 0; i < all.size(); ++i) members[i] = static_cast<std::uint32_t>(i);
    stack.push_back({0, 0, std::move(members)});
  }
  while (!stack.empty()) {
    Task t = std::move(stack.back());
    stack.pop_back();
    if (t.level == options.levels || t.members.size() <= 1) continue;
    std::vector<std::pair<OrbDescriptor, std::vector<std::uint32_t>>> groups;
    if (static_cast<int>(t.members.size()) <= options.branching) {
      // One leaf per descriptor (DBoW2's rule for small nodes).
      for (std::uint32_t m : t.members) groups.push_back({all[m], {m}});
    } else {
      groups = trainer.Cluster(t.members);
      if (groups.size() == 1) continue;  // identical descriptors: stays a leaf
    }
    // Children in reverse on the stack so that they are expanded in order.
    std::vector<Task> children;
    for (auto& [centre, members] : groups) {
      Node n;
      n.parent = t.node;
      n.descriptor = centre;
      voc.nodes_.push_back(n);
      children.push_back({static_cast<std::uint32_t>(voc.nodes_.size() - 1), t.level + 1, std::move(members)});
    }
    for (auto it = children.rbegin(); it != children.rend(); ++it) stack.push_back(std::move(*it));
  }
  // Words are the leaves, numbered in node order.
  std::vector<char> has_child(voc.nodes_.size(), 0);
  for (std::size_t i = 1; i < voc.nodes_.size(); ++i) has_child[voc.nodes_[i].parent] = 1;
  std::int32_t next = 0;
  for (std::size_t i = 0; i < voc.nodes_.size(); ++i)
    if (!has_child[i]) voc.nodes_[i].word = next++;
  voc.BuildFromNodes();

  // idf weights from the images that contain each word.
  std::vector<std::uint32_t> images_with(voc.words_.size(), 0);
  std::vector<std::uint32_t> last_image(voc.words_.size(), 0xFFFFFFFFu);
  for (std::size_t i = 0; i < all.size(); ++i) {
    const int w = voc.WordOf(all[i]);
    if (last_image[w] != image_of[i]) {
      last_image[w] = image_of[i];
      images_with[w]++;
    }
  }
  const double n = static_cast<double>(images.size());
  for (std::size_t w = 0; w < voc.words_.size(); ++w)
    voc.nodes_[voc.words_[w]].weight =
        images_with[w] > 0 ? static_cast<float>(std::log(n / images_with[w])) : 0.0f;
  return voc;
}

void OrbVocabulary::BuildFromNodes() {
  for (Node& n : nodes_) n.children.clear();
  int num_words = 0;
  for (const Node& n : nodes_) num_words += n.word >= 0;
  words_.assign(num_words, 0);
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (i > 0) nodes_[nodes_[i].parent].children.push_back(static_cast<std::uint32_t>(i));
    if (nodes_[i].word >= 0) words_[nodes_[i].word] = static_cast<std::uint32_t>(i);
  }
}

int OrbVocabulary::WordOf(const OrbDescriptor& d) const {
  MAGIST3R_CHECK(!nodes_.empty(), "WordOf on an empty vocabulary");
  std::uint32_t node = 0;
  while (!nodes_[node].children.empty()) {
    int best_d = std::numeric_limits<int>::max();
    std::uint32_t best = nodes_[node].children[0];
    for (std::uint32_t c : nodes_[node].children) {
      const int dist = HammingDistance(d, nodes_[c].descriptor);
      if (dist < best_d) {
        best_d = dist;
        best = c;
      }
    }
    node = best;
  }
  return nodes_[node].word;
}

BowVector OrbVocabulary::Transform(const std::vector<OrbDescriptor>& descriptors) const {
  BowVector bow;
  if (descriptors.empty() || nodes_.empty()) return bow;
  std::vector<std::uint32_t> words;
  words.reserve(descriptors.size());
  for (const auto& d : descriptors) words.push_back(static_cast<std::uint32_t>(WordOf(d)));
  std::sort(words.begin(), words.end());
  double total = 0;
  for (std::size_t i = 0; i < words.size();) {
    std::size_t j = i;
    while (j < words.size() && words[j] == words[i]) ++j;
    const double v = static_cast<double>(j - i) / words.size() * WordWeight(static_cast<int>(words[i]));
    if (v > 0) {
      bow.emplace_back(words[i], static_cast<float>(v));
      total += v;
    }
    i = j;
  }
  if (total <= 0) return {};
  for (auto& [w, v] : bow) v = static_cast<float>(v / total);
  return bow;
}

double OrbVocabulary::Score(const BowVector& a, const BowVector& b) {
  // For L1-normalised non-negative vectors 1 - |a - b|_1 / 2 = sum min(a_i, b_i).
  double s = 0;
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (a[i].first < b[j].first) {
      ++i;
    } else if (b[j].first < a[i].first) {
      ++j;
    } else {
      s += std::min(a[i].second, b[j].second);
      ++i;
      ++j;
    }
  }
  return std::clamp(s, 0.0, 1.0);
}

bool OrbVocabulary::operator==(const OrbVocabulary& o) const {
  return branching_ == o.branching_ && levels_ == o.levels_ &&
         num_training_images_ == o.num_training_images_ && nodes_ == o.nodes_;
}

void OrbVocabulary::Save(const std::string& path) const {
  MAGIST3R_REQUIRE(!nodes_.empty(), "cannot save an empty ORB vocabulary to ", path);
  std::vector<std::uint8_t> buf;
  buf.reserve(kHeaderBytes + nodes_.size() * kNodeBytes + 8);
  buf.insert(buf.end(), kMagic, kMagic + 8);
  Put(buf, kVersion);
  Put(buf, static_cast<std::uint32_t>(branching_));
  Put(buf, static_cast<std::uint32_t>(levels_));
  Put(buf, static_cast<std::uint32_t>(nodes_.size()));
  Put(buf, static_cast<std::uint32_t>(words_.size()));
  Put(buf, num_training_images_);
  for (const Node& n : nodes_) {
    Put(buf, n.parent);
    Put(buf, n.word);
    Put(buf, n.weight);
    for (std::uint64_t w : n.descriptor) Put(buf, w);
  }
  Put(buf, Fnv1a(buf.data(), buf.size()));
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  MAGIST3R_REQUIRE(out.good(), "cannot write the ORB vocabulary file ", path);
  out.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  out.close();
  MAGIST3R_REQUIRE(out.good(), "writing the ORB vocabulary file ", path, " failed");
}

OrbVocabulary OrbVocabulary::Load(const std::string& path) {
  {
    std::error_code ec;  // a FIFO or device would block: only regular files
    MAGIST3R_REQUIRE(!std::filesystem::exists(path, ec) || std::filesystem::is_regular_file(path, ec),
                     "ORB vocabulary file ", path, " is not a regular file");
  }
  std::ifstream in(path, std::ios::binary);
  MAGIST3R_REQUIRE(in.good(), "ORB vocabulary file ", path,
                   " cannot be opened (missing? train one with `magist3r vocabulary`)");
  std::vector<std::uint8_t> buf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string what = StrCat("ORB vocabulary file ", path);
  MAGIST3R_REQUIRE(buf.size() >= kHeaderBytes + 8, what, " is truncated (", buf.size(), " bytes)");
  MAGIST3R_REQUIRE(std::memcmp(buf.data(), kMagic, 8) == 0, what,
                   " is not a magist3r ORB vocabulary (bad magic)");
  std::size_t pos = 8;
  const auto version = Get<std::uint32_t>(buf, pos);
  MAGIST3R_REQUIRE(version == kVersion, what, " has format version ", version, "; this build reads version ",
                   kVersion);
  OrbVocabulary voc;
  voc.branching_ = static_cast<int>(Get<std::uint32_t>(buf, pos));
  voc.levels_ = static_cast<int>(Get<std::uint32_t>(buf, pos));
  const auto num_nodes = Get<std::uint32_t>(buf, pos);
  const auto num_words = Get<std::uint32_t>(buf, pos);
  voc.num_training_images_ = Get<std::uint64_t>(buf, pos);
  MAGIST3R_REQUIRE(voc.branching_ >= 2 && voc.branching_ <= 256 && voc.levels_ >= 1 && voc.levels_ <= 8,
                   what, " is corrupt: branching ", voc.branching_, ", levels ", voc.levels_);
  MAGIST3R_REQUIRE(num_nodes >= 1 && num_words >= 1 && num_words <= num_nodes, what,
                   " is corrupt: ", num_nodes, " nodes, ", num_words, " words");
  const std::size_t expected = kHeaderBytes + static_cast<std::size_t>(num_nodes) * kNodeBytes + 8;
  MAGIST3R_REQUIRE(buf.size() == expected, what, " is ", buf.size() < expected ? "truncated" : "too long",
                   ": ", buf.size(), " bytes, expected ", expected, " for ", num_nodes, " nodes");
  std::uint64_t stored_hash;
  std::memcpy(&stored_hash, buf.data() + expected - 8, 8);
  MAGIST3R_REQUIRE(stored_hash == Fnv1a(buf.data(), expected - 8), what,
                   " is corrupt: checksum mismatch");
  voc.nodes_.resize(num_nodes);
  std::vector<char> word_seen(num_words, 0), has_child(num_nodes, 0);
  for (std::uint32_t i = 0; i < num_nodes; ++i) {
    Node& n = voc.nodes_[i];
    n.parent = Get<std::uint32_t>(buf, pos);
    n.word = Get<std::int32_t>(buf, pos);
    n.weight = Get<float>(buf, pos);
    for (auto& w : n.descriptor) w = Get<std::uint64_t>(buf, pos);
    MAGIST3R_REQUIRE(i == 0 ? n.parent == kNoParent : n.parent < i, what, " is corrupt: node ", i,
                     " has parent ", n.parent);
    if (i > 0) has_child[n.parent] = 1;
    MAGIST3R_REQUIRE(std::isfinite(n.weight) && n.weight >= 0, what, " is corrupt: node ", i, " weight ",
                     n.weight);
    if (n.word >= 0) {
      MAGIST3R_REQUIRE(static_cast<std::uint32_t>(n.word) < num_words && !word_seen[n.word], what,
                       " is corrupt: node ", i, " has word ", n.word);
      word_seen[n.word] = 1;
    }
  }
  for (std::uint32_t i = 0; i < num_nodes; ++i)
    MAGIST3R_REQUIRE((voc.nodes_[i].word >= 0) == !has_child[i], what, " is corrupt: node ", i,
                     has_child[i] ? " has children and a word" : " is a leaf without a word");
  MAGIST3R_REQUIRE(std::count(word_seen.begin(), word_seen.end(), 1) == static_cast<long>(num_words), what,
                   " is corrupt: some of its ", num_words, " words have no node");
  voc.BuildFromNodes();
  return voc;
}

}  // namespace magist3r
