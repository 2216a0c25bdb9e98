// Sharded builds (build-dataset --shard K/N) and their merge (pairdepth dataset merge).

#include <charconv>
#include <map>
#include <set>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {

namespace fs = std::filesystem;

void ParseShard(const std::string& text, int* index, int* count) {
  const size_t slash = text.find('/');
  bool ok = slash != std::string::npos;
  if (ok) {
    const std::string k = text.substr(0, slash), n = text.substr(slash + 1);
    const auto rk = std::from_chars(k.data(), k.data() + k.size(), *index);
    const auto rn = std::from_chars(n.data(), n.data() + n.size(), *count);
    ok = !k.empty() && !n.empty() && rk.ec == std::errc() && rk.ptr == k.data() + k.size() &&
         rn.ec == std::errc() && rn.ptr == n.data() + n.size();
  }
  if (!ok || *count < 1 || *index < 0 || *index >= *count) {
    THROW_INPUT_ERROR << "--shard '" << text << "': expected K/N with 0 <= K < N (e.g. 0/4)";
  }
}

MergeReport MergeDatasetShards(const std::vector<fs::path>& shards, const fs::path& out,
                               bool force) {
  if (shards.empty()) THROW_INPUT_ERROR << "dataset merge: no shard given";
  CheckOutputPathFree(out, force);
  struct Shard {
    fs::path path;
    DatasetManifest manifest;
    int index = 0;
  };
  std::vector<Shard> read;
  std::map<int, size_t> by_index;
  int count = 0;
  size_t total = 0;
  std::string build;
  Json options;
  for (const fs::path& path : shards) {
    Shard s;
    s.path = path;
    s.manifest = ReadManifest(path);
    const std::string file = (path / "manifest.json").string();
    const Json& o = s.manifest.options;
    if (!o.is_object() || !o.contains("shard")) {
      THROW_INPUT_ERROR << file << ": not a shard (build-dataset --shard K/N makes shards)";
    }
    const JsonField f(file, &o.at("shard"), "options.shard");
    s.index = static_cast<int>(f["index"].Integer());
    const int n = static_cast<int>(f["count"].PositiveInteger());
    const std::string b = f["build_fnv1a64"].String();
    Json rest = o;
    rest.erase("shard");
    if (read.empty()) {
      count = n;
      total = static_cast<size_t>(f["sequences"].PositiveInteger());
      build = b;
      options = rest;
    } else if (b != build || n != count || rest != options) {
      THROW_INPUT_ERROR << file << ": a shard of another build than " << read.front().path.string()
                        << " (other pairs or options); merge the shards of one build";
    }
    if (!s.manifest.first_level.is_null()) {
      THROW_INPUT_ERROR << file
                        << ": holds first-level predictions; merge shards before "
                           "training the stack";
    }
    if (by_index.count(s.index) > 0) {
      THROW_INPUT_ERROR << file << ": shard " << s.index << "/" << count << " given twice (also "
                        << read[by_index[s.index]].path.string() << ")";
    }
    by_index[s.index] = read.size();
    read.push_back(std::move(s));
  }
  for (int k = 0; k < count; ++k) {
    if (by_index.count(k) == 0) {
      THROW_INPUT_ERROR << "dataset merge: shard " << k << "/" << count << " is missing ("
                        << read.size() << " of " << count << " given)";
    }
  }
  // Pair k of the build is shard k % N's (k / N)-th sequence.
  DatasetManifest merged;
  const DatasetManifest& first = read.front().manifest;
  merged.max_gap_s = first.max_gap_s;
  merged.mask_source = first.mask_source;
  merged.options = options;
  std::vector<std::pair<const Shard*, const DatasetSequence*>> order;
  for (size_t k = 0; k < total; ++k) {
    const Shard& s = read[by_index[static_cast<int>(k % static_cast<size_t>(count))]];
    const size_t at = k / static_cast<size_t>(count);
    if (at >= s.manifest.sequences.size()) {
      THROW_INPUT_ERROR << (s.path / "manifest.json").string() << ": has "
                        << s.manifest.sequences.size() << " sequences, shard " << s.index << "/"
                        << count << " of " << total << " pairs needs more";
    }
    order.push_back({&s, &s.manifest.sequences[at]});
  }
  StagedDirectory staged(out, force);
  MergeReport report;
  report.shards = read.size();
  for (const auto& [shard, seq] : order) {
    merged.sequences.push_back(*seq);
    for (const DatasetSample& sample : shard->manifest.samples) {
      if (sample.sequence == seq->name) merged.samples.push_back(sample);
    }
    fs::copy(shard->path / seq->name, staged.path() / seq->name, fs::copy_options::recursive);
  }
  WriteJsonFile(staged.path() / "manifest.json", ManifestToJson(merged), true);
  staged.Commit();
  report.sequences = merged.sequences.size();
  report.samples = merged.samples.size();
  return report;
}

}  // namespace pairdepth
