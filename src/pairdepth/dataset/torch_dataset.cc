#include "pairdepth/dataset/torch_dataset.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include "pairdepth/util/check.h"

namespace pairdepth {

namespace {

torch::Tensor FloatMatToTensor(const cv::Mat& m) {
  THROW_CHECK_EQ(m.type(), CV_32FC1);
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  return torch::from_blob(const_cast<float*>(c.ptr<float>()), {1, c.rows, c.cols}, torch::kFloat32)
      .clone();
}

}  // namespace

SampleTensors SampleToTensors(const SampleImages& im) {
  THROW_CHECK_EQ(im.lq_color.type(), CV_8UC3);
  THROW_CHECK_EQ(im.mask.type(), CV_8UC1);
  SampleTensors t;
  const cv::Mat color = im.lq_color.isContinuous() ? im.lq_color : im.lq_color.clone();
  t.color = torch::from_blob(const_cast<uint8_t*>(color.ptr<uint8_t>()),
                             {color.rows, color.cols, 3}, torch::kUInt8)
                .flip({2})
                .permute({2, 0, 1})
                .contiguous();
  t.depth_m = FloatMatToTensor(im.lq_depth_m);
  t.target_m = FloatMatToTensor(im.target_depth_m);
  const cv::Mat mask = im.mask.isContinuous() ? im.mask : im.mask.clone();
  t.mask = torch::from_blob(const_cast<uint8_t*>(mask.ptr<uint8_t>()), {1, mask.rows, mask.cols},
                            torch::kUInt8)
               .gt(0)
               .to(torch::kUInt8);
  if (!im.first_level_depth_m.empty()) t.first_level_m = FloatMatToTensor(im.first_level_depth_m);
  return t;
}

SampleStore::SampleStore(std::filesystem::path dataset_dir, const DatasetManifest* manifest,
                         std::vector<const DatasetSample*> samples, size_t cache_bytes)
    : dir_(std::move(dataset_dir)), manifest_(manifest), samples_(std::move(samples)) {
  THROW_CHECK_NOTNULL(manifest_);
  cache_.resize(samples_.size());
  for (size_t i = 0; i < samples_.size(); ++i) {
    const DatasetSequence& seq = manifest_->Sequence(samples_[i]->sequence);
    // colour 3 + depth 4 + target 4 + mask 1 bytes a pixel, + 4 for a first-level prediction.
    const size_t per_pixel = samples_[i]->first_level_depth.empty() ? 12 : 16;
    const size_t bytes =
        static_cast<size_t>(seq.lq_camera.width) * seq.lq_camera.height * per_pixel;
    if (cached_bytes_ + bytes > cache_bytes) break;
    cache_[i] = SampleToTensors(LoadSample(dir_, *manifest_, *samples_[i]));
    cached_bytes_ += bytes;
    ++cached_count_;
  }
}

SampleTensors SampleStore::Get(size_t i) const {
  THROW_CHECK_LT(i, samples_.size());
  if (cache_[i].color.defined()) return cache_[i];
  return SampleToTensors(LoadSample(dir_, *manifest_, *samples_[i]));
}

CropSampler::CropSampler(const SampleStore* store, const CropOptions& options, uint64_t seed)
    : store_(store), options_(options), rng_(seed) {
  THROW_CHECK_NOTNULL(store_);
  THROW_CHECK_GT(store_->size(), 0u);
  THROW_CHECK_GT(options_.crop, 0);
  THROW_CHECK_GT(options_.batch, 0);
}

uint64_t CropSampler::Uniform(uint64_t n) { return n <= 1 ? 0 : rng_() % n; }
double CropSampler::Unit() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }

CropBatch CropSampler::Next() { return NextSlice(0, options_.batch); }

CropBatch CropSampler::NextSlice(int begin, int end) {
  THROW_CHECK_MSG(0 <= begin && begin < end && end <= options_.batch,
                  "crop slice [" << begin << ", " << end << ") of a batch of " << options_.batch);
  CropBatch b;
  std::vector<torch::Tensor> colors, depths, targets, masks;
  for (int k = 0; k < options_.batch; ++k) {
    const bool mine = begin <= k && k < end;
    const SampleTensors s = store_->Get(Uniform(store_->size()));
    const int64_t h = s.depth_m.size(1), w = s.depth_m.size(2);
    const int64_t ch = std::min<int64_t>(options_.crop, h),
                  cw = std::min<int64_t>(options_.crop, w);
    int64_t y0 = static_cast<int64_t>(Uniform(h - ch + 1));
    int64_t x0 = static_cast<int64_t>(Uniform(w - cw + 1));
    if (Unit() < options_.focus_share) {
      // Centre on a random pixel the loss sees, if the frame has any.
      const torch::Tensor seen = (s.target_m.gt(0) & s.mask.gt(0)).reshape({-1}).nonzero();
      if (seen.size(0) > 0) {
        const int64_t p = seen[static_cast<int64_t>(Uniform(seen.size(0)))].item<int64_t>();
        y0 = std::clamp<int64_t>(p / w - ch / 2, 0, h - ch);
        x0 = std::clamp<int64_t>(p % w - cw / 2, 0, w - cw);
      }
    }
    const bool flip = options_.flip && Unit() < 0.5;
    if (!mine) {
      if (options_.color_jitter > 0.0) {
        for (int d = 0; d < 4; ++d) Unit();  // the brightness and three gains
      }
      continue;
    }
    auto crop = [&](const torch::Tensor& t) {
      torch::Tensor c = t.slice(1, y0, y0 + ch).slice(2, x0, x0 + cw);
      return flip ? c.flip({2}) : c;
    };
    torch::Tensor color = crop(s.color).to(torch::kFloat32).div(255.0);
    if (options_.color_jitter > 0.0) {
      const double j = options_.color_jitter;
      const double brightness = (2.0 * Unit() - 1.0) * j;
      std::array<float, 3> gains{};
      for (float& g : gains) g = static_cast<float>(std::exp(brightness + (Unit() - 0.5) * j));
      color =
          color.mul(torch::tensor({gains[0], gains[1], gains[2]}).view({3, 1, 1})).clamp(0.0, 1.0);
    }
    colors.push_back(color);
    depths.push_back(crop(s.depth_m));
    targets.push_back(crop(s.target_m));
    masks.push_back(crop(s.mask).to(torch::kFloat32));
    b.y0.push_back(y0);
    b.x0.push_back(x0);
    b.frame_height.push_back(h);
    b.frame_width.push_back(w);
    b.flipped.push_back(flip);
  }
  // Crops of frames smaller than the crop size differ in size; stacking needs one size.
  for (size_t k = 1; k < depths.size(); ++k) {
    THROW_CHECK_MSG(depths[k].sizes() == depths[0].sizes(),
                    "samples of different sizes below the crop size; use a smaller --crop");
  }
  b.color = torch::stack(colors);
  b.depth_m = torch::stack(depths);
  b.target_m = torch::stack(targets);
  b.mask = torch::stack(masks);
  return b;
}

std::string CropSampler::State() const {
  std::ostringstream out;
  out << rng_;
  return out.str();
}

void CropSampler::SetState(const std::string& state) {
  std::istringstream in(state);
  in >> rng_;
  THROW_CHECK_MSG(!in.fail(), "bad sampler state");
}

}  // namespace pairdepth
