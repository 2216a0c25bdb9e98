// The ONNX exporter: pairdepth's two networks written op by op from their weights. The
// graph mirrors nn/unet.cc and nn/temporal_unet.cc line for line (hole fill, channel
// assembly, padding, encoder/decoder, residual); the tests compare it with LibTorch
// through OpenCV DNN. Ops are limited to those OpenCV DNN 4.6 runs (no Where, Clip with
// inputs, or Max against a constant; see docs/deploy.md): a select is c*a + (1-c)*b with
// c in {0, 1}, exact for finite a and b.

#include "pairdepth/deploy/onnx_export.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "pairdepth/dataset/mask_settings.h"
#include "pairdepth/deploy/onnx_graph.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

#ifndef PAIRDEPTH_VERSION
#define PAIRDEPTH_VERSION "unknown"
#endif

namespace pairdepth {

namespace fs = std::filesystem;

void ExportOptions::Check() const {
  if ((height > 0) != (width > 0) || height < 0 || width < 0) {
    THROW_INPUT_ERROR << "--height " << height << " --width " << width
                      << ": give both (a fixed size) or neither (--dynamic)";
  }
  if (height > 8192 || width > 8192) {
    THROW_INPUT_ERROR << "--height/--width: at most 8192, got " << height << "x" << width;
  }
  if (opset < 13 || opset > 17) {
    THROW_INPUT_ERROR << "--opset " << opset << ": pairdepth exports opsets 13 to 17";
  }
}

fs::path StreamSpecPath(const fs::path& onnx_file) {
  fs::path p = onnx_file;
  p.replace_extension("");
  return p.string() + kStreamSpecSuffix;
}

namespace {

constexpr int kFloat = onnx::TensorProto_DataType_FLOAT;
constexpr int kHalf = onnx::TensorProto_DataType_FLOAT16;

// A plane size: fixed (h, w) or symbolic (`hw`, an INT64 [2] tensor (H, W)).
struct Size2 {
  int64_t h = -1, w = -1;
  std::string hw;
  bool fixed() const { return h >= 0; }
};

std::vector<float> ToFloats(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

std::vector<int64_t> Dims(const torch::Tensor& t) {
  return std::vector<int64_t>(t.sizes().begin(), t.sizes().end());
}

// The graph under construction with pairdepth's building blocks.
class Emitter {
 public:
  Emitter(OnnxGraphBuilder* b, bool half, int fill_levels)
      : b_(*b), half_(half), fill_levels_(fill_levels) {}

  OnnxGraphBuilder& b() { return b_; }
  int64_t parameters() const { return parameters_; }

  std::string Op(const std::string& op, const std::vector<std::string>& in,
                 const std::vector<OnnxAttr>& attrs = {}, const std::string& hint = "") {
    return b_.Node(op, in, attrs, hint);
  }
  std::string Add(const std::string& a, const std::string& c) { return Op("Add", {a, c}); }
  std::string Sub(const std::string& a, const std::string& c) { return Op("Sub", {a, c}); }
  std::string Mul(const std::string& a, const std::string& c) { return Op("Mul", {a, c}); }
  std::string Div(const std::string& a, const std::string& c) { return Op("Div", {a, c}); }
  std::string Relu(const std::string& a) { return Op("Relu", {a}); }
  // A float scalar broadcast over NCHW tensors ([1,1,1,1]: OpenCV DNN 4.6 broadcasts that
  // shape, not every shape ONNX allows).
  std::string S(double v) { return b_.Float({static_cast<float>(v)}, {1, 1, 1, 1}); }
  std::string Concat(const std::vector<std::string>& in, int64_t axis) {
    return Op("Concat", in, {{"axis", axis}});
  }
  // 1 where a > threshold, else 0 (float).
  std::string Greater01(const std::string& a, double threshold) {
    return Op("Cast", {Op("Greater", {a, S(threshold)})}, {{"to", int64_t{kFloat}}});
  }
  // c ? a : b for c in {0, 1} and finite a, b (exact: 1*a + 0*b).
  std::string Select(const std::string& c, const std::string& a, const std::string& x) {
    return Add(Mul(c, a), Mul(Sub(S(1.0), c), x));
  }

  // --- sizes -------------------------------------------------------------------------
  Size2 HalfCeil(const Size2& s) {
    if (s.fixed()) return Size2{(s.h + 1) / 2, (s.w + 1) / 2, ""};
    return Size2{-1, -1, Div(Add(s.hw, b_.Int64({1, 1})), b_.Int64({2, 2}))};
  }
  std::string HwTensor(const Size2& s) { return s.fixed() ? b_.Int64({s.h, s.w}) : s.hw; }

  // Zero padding at the bottom/right to even sizes (for the fill's 2x2 pooling; zeros add
  // nothing to the sums and weights).
  std::string PadEven(const std::string& x, const Size2& s) {
    if (s.fixed()) {
      if (s.h % 2 == 0 && s.w % 2 == 0) return x;
      return Op("Pad", {x, b_.Int64({0, 0, 0, 0, 0, 0, s.h % 2, s.w % 2})},
                {{"mode", std::string("constant")}});
    }
    const std::string two = b_.Int64({2, 2});
    const std::string rem = Sub(s.hw, Mul(Div(s.hw, two), two));
    return Op("Pad", {x, Concat({b_.Int64({0, 0, 0, 0, 0, 0}), rem}, 0)},
              {{"mode", std::string("constant")}});
  }
  std::string Pool2(const std::string& x, const char* op) {
    return Op(
        op, {x},
        {{"kernel_shape", std::vector<int64_t>{2, 2}}, {"strides", std::vector<int64_t>{2, 2}}});
  }
  // Nearest 2x upsampling cropped to `s` (PyTorch's nearest interpolation to that size).
  std::string UpsampleTo(const std::string& x, const Size2& s) {
    const std::string up = Op("Resize", {x, "", b_.Float({1, 1, 2, 2}, {4})},
                              {{"mode", std::string("nearest")},
                               {"coordinate_transformation_mode", std::string("asymmetric")},
                               {"nearest_mode", std::string("floor")}});
    if (s.fixed() && s.h % 2 == 0 && s.w % 2 == 0) return up;
    return Op("Slice", {up, b_.Int64({0, 0}), HwTensor(s), b_.Int64({2, 3})});
  }

  // --- the push-pull hole fill (nn/unet.cc FillDepthHoles) -----------------------------
  // The pooling pyramid of a frame size: sizes per level and the in-bounds share of each
  // 2x2 window (1, 1/2 or 1/4), which turns a zero-padded average into PyTorch's
  // ceil-mode average (divided by the in-bounds count). Shared by every fill of the graph.
  struct Pyramid {
    std::vector<Size2> sizes;
    std::vector<std::string> share;  // share[l] for pooling level l-1 into l (l >= 1)
  };
  void MakePyramid(const std::string& ones, const Size2& size) {
    pyramid_.sizes = {size};
    pyramid_.share = {""};
    std::string plane = ones;
    for (int l = 1; l <= fill_levels_; ++l) {
      const Size2& s = pyramid_.sizes.back();
      const std::string q = Pool2(PadEven(plane, s), "AveragePool");
      pyramid_.share.push_back(q);
      pyramid_.sizes.push_back(HalfCeil(s));
      plane = Op("Ceil", {q});
    }
  }
  // `known_valid`: d > 0 as 0/1 when the graph has it already ("" = compute it).
  std::string FillHoles(const std::string& d, const std::string& known_valid = "") {
    THROW_CHECK(!pyramid_.sizes.empty());
    const std::string valid = known_valid.empty() ? Greater01(d, 0.0) : known_valid;
    std::vector<std::string> sums{Mul(d, valid)}, weights{valid};
    for (int l = 1; l <= fill_levels_; ++l) {
      const Size2& s = pyramid_.sizes[l - 1];
      const std::string& q = pyramid_.share[l];
      sums.push_back(Div(Pool2(PadEven(sums.back(), s), "AveragePool"), q));
      weights.push_back(Div(Pool2(PadEven(weights.back(), s), "AveragePool"), q));
    }
    std::string filled;
    for (int l = fill_levels_; l >= 0; --l) {
      const std::string has = Greater01(weights[l], 1e-6);
      // sums / clamp_min(w, 1e-6): where `has`, w itself; elsewhere any non-zero divisor.
      const std::string mean = Div(sums[l], Add(weights[l], Sub(S(1.0), has)));
      if (filled.empty()) {
        filled = Mul(has, mean);
        continue;
      }
      filled = Select(has, mean, UpsampleTo(filled, pyramid_.sizes[l]));
    }
    return Select(valid, d, filled);
  }
  // nn/unet.cc FillDepthHolesWithinMask.
  std::string FillHolesWithinMask(const std::string& d, const std::string& mask,
                                  const std::string& known_valid = "") {
    const std::string valid = known_valid.empty() ? Greater01(d, 0.0) : known_valid;
    const std::string in_mask = Greater01(mask, 0.5);
    const std::string inside = FillHoles(Mul(d, in_mask));
    const std::string all = FillHoles(d, valid);
    const std::string use_inside = Mul(in_mask, Greater01(inside, 0.0));
    return Select(valid, d, Select(use_inside, inside, all));
  }

  // --- the network's input -------------------------------------------------------------
  // MeshGrid over the full frame: [N,2,H,W], from the zero plane [N,1,H,W].
  std::string MeshGrid(const std::string& zeros, const Size2& s) {
    std::string xs, ys;  // [1,1,W,1] and [1,1,H,1]
    if (s.fixed()) {
      std::vector<float> x(s.w), y(s.h);
      const float sx = static_cast<float>(2.0 / static_cast<double>(s.w));
      const float sy = static_cast<float>(2.0 / static_cast<double>(s.h));
      for (int64_t j = 0; j < s.w; ++j) x[j] = (static_cast<float>(j) + 0.5f) * sx - 1.0f;
      for (int64_t i = 0; i < s.h; ++i) y[i] = (static_cast<float>(i) + 0.5f) * sy - 1.0f;
      xs = b_.Weight("grid_x", x, {1, 1, s.w, 1});
      ys = b_.Weight("grid_y", y, {1, 1, s.h, 1});
    } else {
      const auto axis = [&](int64_t k, const char* name) {
        const std::string n = Op("Cast", {Op("Slice", {s.hw, b_.Int64({k}), b_.Int64({k + 1})})},
                                 {{"to", int64_t{kFloat}}});
        const std::string r =
            Op("Range", {b_.Float({0.0f}, {}), Op("Squeeze", {n}), b_.Float({1.0f}, {})});
        const std::string one = b_.Float({1.0f}, {1});
        const std::string v =
            Sub(Mul(Add(r, b_.Float({0.5f}, {1})), Div(b_.Float({2.0f}, {1}), n)), one);
        return Op("Reshape", {v, b_.Int64({1, 1, -1, 1})}, {}, name);
      };
      xs = axis(1, "grid_x");
      ys = axis(0, "grid_y");
    }
    // OpenCV DNN 4.6 broadcasts [1,1,H,1] over [N,1,H,W] but not [1,1,1,W]: the x channel
    // is built transposed.
    const std::vector<OnnxAttr> swap{{"perm", std::vector<int64_t>{0, 1, 3, 2}}};
    const std::string gx = Op("Transpose", {Add(Op("Transpose", {zeros}, swap), xs)}, swap);
    const std::string gy = Add(zeros, ys);
    return Concat({gx, gy}, 1);
  }

  // Replicate padding to a multiple (nn/unet.cc PadToMultiple) and the crop back.
  struct Padded {
    std::string x;
    std::string starts, ends;  // INT64 [2] for the crop; empty when nothing was padded
    Size2 size;                // the padded size
  };
  Padded PadToMultiple(const std::string& x, const Size2& s, int64_t m) {
    Padded out;
    if (s.fixed()) {
      const int64_t ph = (m - s.h % m) % m, pw = (m - s.w % m) % m;
      out.size = Size2{s.h + ph, s.w + pw, ""};
      if (ph == 0 && pw == 0) {
        out.x = x;
        return out;
      }
      const int64_t top = ph / 2, left = pw / 2;
      out.x = Op("Pad", {x, b_.Int64({0, 0, top, left, 0, 0, ph - top, pw - left})},
                 {{"mode", std::string("edge")}});
      out.starts = b_.Int64({top, left});
      out.ends = b_.Int64({top + s.h, left + s.w});
      return out;
    }
    const std::string mm = b_.Int64({m, m});
    const std::string padded = Mul(Div(Add(s.hw, b_.Int64({m - 1, m - 1})), mm), mm);
    const std::string total = Sub(padded, s.hw);
    const std::string before = Div(total, b_.Int64({2, 2}));
    const std::string after = Sub(total, before);
    const std::string zero2 = b_.Int64({0, 0});
    out.x =
        Op("Pad", {x, Concat({zero2, before, zero2, after}, 0)}, {{"mode", std::string("edge")}});
    out.starts = before;
    out.ends = Add(before, s.hw);
    out.size = Size2{-1, -1, padded};
    return out;
  }
  std::string Crop(const std::string& x, const Padded& p) {
    if (p.starts.empty()) return x;
    return Op("Slice", {x, p.starts, p.ends, b_.Int64({2, 3})});
  }

  // --- layers ----------------------------------------------------------------------------
  // A convolution, with the eval-mode BatchNorm after it folded in when `bn` is given.
  std::string Conv(const std::string& x, torch::nn::Conv2dImpl& conv,
                   torch::nn::BatchNorm2dImpl* bn, const std::string& name) {
    const auto& o = conv.options;
    const int64_t k = o.kernel_size()->at(0);
    const int64_t pad = c10::get<torch::ExpandingArray<2>>(o.padding())->at(0);
    THROW_CHECK_EQ(o.stride()->at(0), 1);
    THROW_CHECK_EQ(o.groups(), 1);
    torch::Tensor w = conv.weight.detach().to(torch::kFloat64);
    const int64_t out_channels = w.size(0);
    torch::Tensor bias = conv.bias.defined() ? conv.bias.detach().to(torch::kFloat64)
                                             : torch::zeros({out_channels}, torch::kFloat64);
    if (bn != nullptr) {
      const torch::Tensor scale =
          bn->weight.detach().to(torch::kFloat64) /
          torch::sqrt(bn->running_var.detach().to(torch::kFloat64) + bn->options.eps());
      w = w * scale.view({-1, 1, 1, 1});
      bias = bn->bias.detach().to(torch::kFloat64) +
             (bias - bn->running_mean.detach().to(torch::kFloat64)) * scale;
    }
    parameters_ += w.numel() + bias.numel();
    const std::string wn = b_.Weight(name + ".weight", ToFloats(w), Dims(w), half_);
    const std::string bn_name = b_.Weight(name + ".bias", ToFloats(bias), {out_channels}, half_);
    return Op("Conv", {x, wn, bn_name},
              {{"kernel_shape", std::vector<int64_t>{k, k}},
               {"pads", std::vector<int64_t>{pad, pad, pad, pad}},
               {"strides", std::vector<int64_t>{1, 1}}},
              name);
  }
  std::string ConvTranspose(const std::string& x, torch::nn::ConvTranspose2dImpl& up,
                            const std::string& name) {
    const auto& o = up.options;
    THROW_CHECK_EQ(o.kernel_size()->at(0), 2);
    THROW_CHECK_EQ(o.stride()->at(0), 2);
    parameters_ += up.weight.numel() + up.bias.numel();
    const std::string wn = b_.Weight(name + ".weight", ToFloats(up.weight), Dims(up.weight), half_);
    const std::string bn = b_.Weight(name + ".bias", ToFloats(up.bias), Dims(up.bias), half_);
    return Op(
        "ConvTranspose", {x, wn, bn},
        {{"kernel_shape", std::vector<int64_t>{2, 2}}, {"strides", std::vector<int64_t>{2, 2}}},
        name);
  }
  // The network body's precision: FP16 casts at its edges with --fp16.
  std::string ToBody(const std::string& x) {
    return half_ ? Op("Cast", {x}, {{"to", int64_t{kHalf}}}) : x;
  }
  std::string FromBody(const std::string& x) {
    return half_ ? Op("Cast", {x}, {{"to", int64_t{kFloat}}}) : x;
  }

 private:
  OnnxGraphBuilder& b_;
  bool half_;
  int fill_levels_;
  Pyramid pyramid_;
  int64_t parameters_ = 0;
};

// The dims of a frame tensor [N, channels, H, W]: fixed (batch 1) or symbolic.
struct FrameDims {
  OnnxDim n = int64_t{1}, h = int64_t{0}, w = int64_t{0};
  explicit FrameDims(const ExportOptions& o)
      : n(o.height > 0 ? OnnxDim(int64_t{1}) : OnnxDim("N")),
        h(o.height > 0 ? OnnxDim(int64_t{o.height}) : OnnxDim("H")),
        w(o.height > 0 ? OnnxDim(int64_t{o.width}) : OnnxDim("W")) {}
  std::vector<OnnxDim> Of(int64_t channels) const { return {n, channels, h, w}; }
};

// The frame's tensors every export starts from.
struct FrameTensors {
  Size2 size;
  std::string depth, color, mask;  // mask: the input, or the ones plane without one
  std::string valid, zeros, ones;
};

FrameTensors DeclareFrameInputs(OnnxGraphBuilder& b, Emitter& e, const ExportOptions& options,
                                bool mask_input) {
  const bool fixed = options.height > 0;
  const FrameDims dims(options);
  FrameTensors f;
  f.depth = b.Input("depth", kFloat, dims.Of(1), "LQ depth in metres, 0 = no depth");
  f.color = b.Input("color", kFloat, dims.Of(3),
                    "LQ colour registered to the depth view, RGB in [0, 1], NCHW");
  if (mask_input) {
    f.mask = b.Input("mask", kFloat, dims.Of(1),
                     "foreground mask, 1 inside, 0 outside (made as the model's training "
                     "mask; metadata 'mask')");
  }
  if (fixed) {
    f.size = Size2{options.height, options.width, ""};
  } else {
    f.size = Size2{-1, -1, e.Op("Slice", {e.Op("Shape", {f.depth}), b.Int64({2}), b.Int64({4})})};
  }
  f.valid = e.Greater01(f.depth, 0.0);
  f.zeros = e.Mul(f.valid, e.S(0.0));
  f.ones = e.Add(f.zeros, e.S(1.0));
  if (!mask_input) f.mask = f.ones;
  return f;
}

// nn/unet.cc CorrectDepth over the whole frame: depth / max(1 + c depth, 0.5), c the grid
// [1,1,rows,cols] resized to the frame (Resize linear, half_pixel: grid_sample's sampling
// with align_corners false and the border clamped; the grid, not a field at every pixel, so
// the graph grows by rows x cols numbers).
std::string CorrectDepth(Emitter& e, const FrameTensors& f, const torch::Tensor& grid) {
  OnnxGraphBuilder& b = e.b();
  // [1,1,H,W]: a constant at a fixed size; else the shape of the batch's first frame (not
  // Concat([1,1], H W): OpenCV DNN 4.6 folds a Shape of a known shape to the constant its
  // Resize needs, but not that Concat).
  const std::string sizes =
      f.size.fixed()
          ? b.Int64({1, 1, f.size.h, f.size.w})
          : e.Op("Shape", {e.Op("Slice", {f.depth, b.Int64({0}), b.Int64({1}), b.Int64({0})})});
  // OpenCV DNN 4.6 connects only computed inputs to a layer, so Resize's data must not be
  // an initializer: the grid is added to a zero plane of its size made from the frame.
  const int64_t rows = grid.size(2), cols = grid.size(3);
  const std::string zero =
      e.Op("Slice", {f.zeros, b.Int64({0, 0, 0, 0}), b.Int64({1, 1, 1, 1}), b.Int64({0, 1, 2, 3})});
  const std::string zeros = e.Op(
      "Resize",
      {zero, "", b.Float({1.0f, 1.0f, static_cast<float>(rows), static_cast<float>(cols)}, {4})},
      {{"mode", std::string("nearest")},
       {"coordinate_transformation_mode", std::string("asymmetric")},
       {"nearest_mode", std::string("floor")}});
  const std::string cells =
      e.Add(zeros, b.Weight("depth_correction", ToFloats(grid), {1, 1, rows, cols}));
  const std::string field = e.Op("Resize", {cells, "", b.Float({}, {0}), sizes},
                                 {{"mode", std::string("linear")},
                                  {"coordinate_transformation_mode", std::string("half_pixel")}});
  const std::string half = e.Add(f.zeros, e.S(0.5));
  return e.Div(f.depth, e.Op("Max", {e.Add(e.Mul(field, f.depth), f.ones), half}));
}

// nn/unet.cc AssembleUNetChannels: the 8 normalised channels and the base depth (the LQ
// depth corrected first with a `correction` grid; undefined = none).
std::string AssembleChannels(Emitter& e, const FrameTensors& f, const UNetOptions& options,
                             const InputNormalization& norm, bool have_mask, std::string* base,
                             const torch::Tensor& correction = {}) {
  const std::string depth = correction.defined() ? CorrectDepth(e, f, correction) : f.depth;
  if (!options.fill_holes) {
    *base = depth;
  } else if (options.fill_within_mask && have_mask) {
    *base = e.FillHolesWithinMask(depth, f.mask, f.valid);
  } else {
    *base = e.FillHoles(depth, f.valid);
  }
  OnnxGraphBuilder& b = e.b();
  const std::string mean =
      b.Float({static_cast<float>(norm.color_mean[0]), static_cast<float>(norm.color_mean[1]),
               static_cast<float>(norm.color_mean[2])},
              {1, 3, 1, 1});
  const std::string stdev =
      b.Float({static_cast<float>(norm.color_std[0]), static_cast<float>(norm.color_std[1]),
               static_cast<float>(norm.color_std[2])},
              {1, 3, 1, 1});
  return e.Concat({e.Div(e.Sub(f.color, mean), stdev),
                   e.Div(e.Sub(*base, e.S(norm.depth_offset_m)), e.S(norm.depth_scale_m)), f.valid,
                   f.mask, e.MeshGrid(f.zeros, f.size)},
                  1);
}

template <typename M>
M& Module(torch::nn::Module& root, const std::string& name) {
  auto modules = root.named_modules("", false);
  const std::shared_ptr<torch::nn::Module>* found = modules.find(name);
  THROW_CHECK_MSG(found != nullptr, "the network has no module " << name);
  M* m = (*found)->as<M>();
  THROW_CHECK_MSG(m != nullptr, "module " << name << " is not of the expected type");
  return *m;
}

// The first-level UNet on the assembled input: its depth in metres [N,1,H,W] (before the
// clamp at 0).
std::string EmitUNet(Emitter& e, UNet& net, const FrameTensors& f, bool have_mask) {
  const UNetOptions& o = net->options();
  std::string base;
  const std::string x0 =
      AssembleChannels(e, f, o, net->normalization(), have_mask, &base, net->depth_correction());
  Emitter::Padded padded = e.PadToMultiple(x0, f.size, o.PadMultiple());
  const std::string x = e.ToBody(padded.x);
  torch::nn::Module& root = *net;
  const auto block = [&](const std::string& in, const std::string& name) {
    auto& c1 = Module<torch::nn::Conv2dImpl>(root, name + ".conv1");
    auto& c2 = Module<torch::nn::Conv2dImpl>(root, name + ".conv2");
    torch::nn::BatchNorm2dImpl* bn1 =
        o.batch_norm ? &Module<torch::nn::BatchNorm2dImpl>(root, name + ".bn1") : nullptr;
    torch::nn::BatchNorm2dImpl* bn2 =
        o.batch_norm ? &Module<torch::nn::BatchNorm2dImpl>(root, name + ".bn2") : nullptr;
    const std::string y = e.Relu(e.Conv(in, c1, bn1, name + ".conv1"));
    return e.Relu(e.Conv(y, c2, bn2, name + ".conv2"));
  };
  std::vector<std::string> skips(o.levels);
  std::string pooled_input = x;
  std::string features = block(x, "enc0");
  for (int l = 1; l <= o.levels; ++l) {
    skips[l - 1] = features;
    pooled_input = e.Pool2(pooled_input, "AveragePool");
    features = e.Pool2(features, "MaxPool");
    features = block(e.Concat({features, pooled_input}, 1), "enc" + std::to_string(l));
  }
  for (int l = o.levels - 1; l >= 0; --l) {
    const std::string name = std::to_string(l);
    features = e.ConvTranspose(features, Module<torch::nn::ConvTranspose2dImpl>(root, "up" + name),
                               "up" + name);
    features = block(e.Concat({features, skips[l]}, 1), "dec" + name);
  }
  const std::string head =
      e.FromBody(e.Conv(features, Module<torch::nn::Conv2dImpl>(root, "head"), nullptr, "head"));
  const std::string out = e.Crop(head, padded);
  const double scale = net->normalization().depth_scale_m;
  if (o.residual) return e.Add(base, e.Mul(out, e.S(scale)));
  return e.Add(e.Mul(out, e.S(scale)), e.S(net->normalization().depth_offset_m));
}

// One ConvLSTM cell (nn/temporal_unet.cc): the new (h, c).
std::pair<std::string, std::string> EmitLstm(Emitter& e, ConvLstmCellImpl& cell,
                                             const std::string& x, const std::string& h,
                                             const std::string& c, const std::string& name) {
  const std::string gates = e.Conv(e.Concat({x, h}, 1), *cell.gates, nullptr, name + ".gates");
  const std::vector<std::string> g = e.b().Nodes("Split", {gates}, 4, {{"axis", int64_t{1}}});
  const std::string i = e.Op("Sigmoid", {g[0]});
  const std::string f = e.Op("Sigmoid", {g[1]});
  const std::string o = e.Op("Sigmoid", {g[2]});
  const std::string cand = e.Op("Tanh", {g[3]});
  const std::string c_next = e.Add(e.Mul(f, c), e.Mul(i, cand));
  const std::string h_next = e.Mul(o, e.Op("Tanh", {c_next}));
  return {h_next, c_next};
}

struct StateTensor {
  std::string input, output;
  int64_t channels = 0, downsample = 1;  // [N, channels, Hpad/downsample, Wpad/downsample]
  bool full_size = false;                // [N,1,H,W] unpadded (the previous-frame channels)
};

// Clamp to [-1, 1] with planes of -1 and 1 (OpenCV DNN 4.6 has no Clip with inputs).
std::string Clamp1(Emitter& e, const FrameTensors& f, const std::string& x) {
  return e.Op("Max", {e.Op("Min", {x, f.ones}), e.Sub(f.zeros, f.ones)});
}

std::map<std::string, std::string> BaseMetadata(const ModelRecord& record, const ExportOptions& o,
                                                const MaskSettings& mask, const char* kind) {
  std::map<std::string, std::string> m;
  m["pairdepth_version"] = PAIRDEPTH_VERSION;
  m["pairdepth_model"] = kind;
  m["source_model"] = fs::absolute(o.model).lexically_normal().string();
  const Json& t = record.training;
  m["training_dataset"] = t.is_object() && t.contains("dataset") ? t["dataset"].dump() : "null";
  m["training_sequences"] =
      t.is_object() && t.contains("sequences") ? t["sequences"].dump() : "null";
  const Json& metrics = record.metrics;
  m["validation_rmse_mm"] = metrics.is_object() && metrics.contains("val_rmse_mm")
                                ? metrics["val_rmse_mm"].dump()
                                : "null";
  m["weights_fnv1a64"] = record.weights_fnv1a64;
  m["depth_unit"] = "metres (input and output); 0 = no depth";
  m["color"] = "RGB in [0, 1], NCHW, registered to the LQ depth view";
  m["mask"] = MaskSettingsToJson(mask).dump();
  m["input_size"] = o.height > 0 ? "fixed " + std::to_string(o.height) + "x" +
                                       std::to_string(o.width) + " (HxW), batch 1"
                                 : "dynamic: any N, H, W up to 8192 (padded inside the graph)";
  m["precision"] =
      o.fp16 ? "fp16 weights and network body; fp32 inputs, outputs, hole fill" : "fp32";
  return m;
}

void DeclareDepthOutputs(OnnxGraphBuilder& b, Emitter& e, const FrameTensors& f,
                         const std::string& depth, bool mask_input, const ExportOptions& options,
                         const std::string& prefix) {
  const FrameDims dims(options);
  // denoise: nan_to_num, then 0 where <= 0 (and outside the mask).
  const std::string full = e.Relu(depth);
  if (mask_input) {
    b.Output(e.Mul(full, e.Greater01(f.mask, 0.5)), prefix + "denoised", kFloat, dims.Of(1),
             "denoised depth, metres, 0 outside the mask");
    b.Output(full, prefix + "denoised_full", kFloat, dims.Of(1),
             "denoised depth, metres, all pixels (denoise --full-frame)");
  } else {
    b.Output(full, prefix + "denoised", kFloat, dims.Of(1), "denoised depth, metres");
  }
}

MaskSettings TrainingMask(const ModelRecord& record, const fs::path& json_file) {
  MaskSettings mask;
  if (record.training.is_object() && record.training.contains("mask")) {
    mask = MaskSettingsFromJson(
        JsonField(json_file.string(), &record.training.at("mask"), "training.mask"));
  }
  return mask;
}

int FillLevels(const ExportOptions& o) {
  if (o.height <= 0) return kDynamicFillLevels;
  // nn/unet.cc: pool until 1x1, at most 16 times.
  int levels = 0;
  for (int64_t h = o.height, w = o.width; (h > 1 || w > 1) && levels < 16; ++levels) {
    h = (h + 1) / 2;
    w = (w + 1) / 2;
  }
  return levels;
}

OnnxExport ExportSingle(const ExportOptions& options) {
  const fs::path folder = SingleFrameModelFolder(options.model);
  if (ReadModelType(folder) != "unet") {
    THROW_INPUT_ERROR << (folder / kModelJsonFile).string()
                      << ": not a first-level UNet; export a stack with --temporal";
  }
  LoadedModel loaded = LoadModel(folder);
  const MaskSettings mask = TrainingMask(loaded.info, folder / kModelJsonFile);
  const bool mask_input = mask.source != MaskSource::kNone;
  OnnxGraphBuilder b("pairdepth_unet");
  Emitter e(&b, options.fp16, FillLevels(options));
  const FrameTensors f = DeclareFrameInputs(b, e, options, mask_input);
  e.MakePyramid(f.ones, f.size);
  const std::string depth = EmitUNet(e, loaded.model, f, true);
  DeclareDepthOutputs(b, e, f, depth, mask_input, options, "");
  std::map<std::string, std::string> meta = BaseMetadata(loaded.info, options, mask, "unet");
  meta["architecture"] = UNetOptionsToJson(loaded.info.architecture).dump();
  OnnxExport out;
  out.model = b.Finish(options.opset, PAIRDEPTH_VERSION, meta,
                       "pairdepth first-level UNet (single frame); docs/deploy.md");
  out.has_mask_input = mask_input;
  out.parameters = e.parameters();
  return out;
}

OnnxExport ExportStack(const ExportOptions& options) {
  // The stack's own checks (L belongs to U, both present) and its reset gap.
  TemporalDenoiserOptions tdo;
  tdo.denoiser.channels_last = false;
  const TemporalDenoiser checked(options.model, tdo);
  LoadedModel first = LoadModel(options.model / "U");
  LoadedTemporalModel second = LoadTemporalModel(options.model / "L");
  const MaskSettings mask = checked.training_mask();
  const bool mask_input = mask.source != MaskSource::kNone;
  const TemporalUNetOptions& lo = second.info.architecture;

  OnnxGraphBuilder b("pairdepth_stack_step");
  Emitter e(&b, options.fp16, FillLevels(options));
  FrameTensors f = DeclareFrameInputs(b, e, options, mask_input);
  e.MakePyramid(f.ones, f.size);
  const bool fixed = options.height > 0;
  const FrameDims dims(options);
  const OnnxDim& n = dims.n;
  const int64_t multiple = lo.PadMultiple();
  // The padded frame size of L, for the state's dims.
  const int64_t hp = fixed ? (options.height + multiple - 1) / multiple * multiple : -1;
  const int64_t wp = fixed ? (options.width + multiple - 1) / multiple * multiple : -1;
  std::vector<StateTensor> states;
  const auto state_dims = [&](const StateTensor& s) -> std::vector<OnnxDim> {
    if (s.full_size) {
      return dims.Of(1);
    }
    const std::string d = std::to_string(s.downsample);
    return {n, s.channels, fixed ? OnnxDim(hp / s.downsample) : OnnxDim("Hpad/" + d),
            fixed ? OnnxDim(wp / s.downsample) : OnnxDim("Wpad/" + d)};
  };
  const int levels = lo.levels;
  const int cells = 2 * levels + 1;
  std::vector<std::string> h_in(cells), c_in(cells);
  for (int k = 0; k < cells; ++k) {
    // Cell k: encoder level k (k <= levels), else decoder level 2*levels - k.
    const int level = k <= levels ? k : 2 * levels - k;
    for (const char* kind : {"h", "c"}) {
      StateTensor s;
      s.input = std::string(kind) + std::to_string(k);
      s.output = s.input + "_out";
      s.channels = int64_t{lo.width} << level;
      s.downsample = int64_t{1} << level;
      b.Input(s.input, kFloat, state_dims(s),
              std::string("ConvLSTM ") + (kind[0] == 'h' ? "hidden" : "cell") + " state of cell " +
                  std::to_string(k) + "; zeros on a stream's first frame");
      (kind[0] == 'h' ? h_in : c_in)[k] = e.ToBody(s.input);
      states.push_back(s);
    }
  }
  std::string prev_first, prev_out;
  if (lo.previous_inputs) {
    for (const char* name : {"previous_first_level", "previous_output"}) {
      StateTensor s;
      s.input = name;
      s.output = s.input + "_out";
      s.full_size = true;
      s.channels = 1;
      b.Input(s.input, kFloat, state_dims(s),
              "the previous frame's channels 9-10 carry, metres; zeros on a stream's first frame");
      states.push_back(s);
    }
    prev_first = "previous_first_level";
    prev_out = "previous_output";
  }

  // U, then L (nn/temporal_unet.cc forward).
  const std::string first_raw = EmitUNet(e, first.model, f, true);
  const std::string first_level = e.Relu(first_raw);  // nan_to_num, clamp_min(0)
  UNetOptions assembly;  // L assembles with the first level's default fill (within the mask)
  std::string lq_base;
  TemporalUNet& net = second.model;
  const InputNormalization& norm = net->normalization();
  std::string x = AssembleChannels(e, f, assembly, norm, true, &lq_base, net->depth_correction());
  const std::string base = e.FillHolesWithinMask(first_level, f.mask);
  x = e.Concat({x, e.Div(e.Sub(base, e.S(norm.depth_offset_m)), e.S(norm.depth_scale_m))}, 1);
  if (lo.previous_inputs) {
    const std::string both = e.Mul(e.Greater01(base, 0.0), e.Greater01(prev_first, 0.0));
    const std::string change =
        Clamp1(e, f, e.Mul(both, e.Div(e.Sub(base, prev_first), e.S(kPreviousScaleM))));
    const std::string lag = Clamp1(e, f,
                                   e.Mul(e.Mul(both, e.Greater01(prev_out, 0.0)),
                                         e.Div(e.Sub(prev_out, base), e.S(kPreviousScaleM))));
    x = e.Concat({x, change, lag}, 1);
  }
  Emitter::Padded padded = e.PadToMultiple(x, f.size, multiple);
  const std::string xb = e.ToBody(padded.x);
  torch::nn::Module& root = *net;
  std::vector<std::string> h_out(cells), c_out(cells);
  const auto stage = [&](const std::string& in, const std::string& conv, const std::string& lstm,
                         int cell) {
    const std::string y =
        e.Relu(e.Conv(in, Module<torch::nn::Conv2dImpl>(root, conv), nullptr, conv));
    auto [h, c] =
        EmitLstm(e, Module<ConvLstmCellImpl>(root, lstm), y, h_in[cell], c_in[cell], lstm);
    h_out[cell] = h;
    c_out[cell] = c;
    return h;
  };
  std::vector<std::string> skips(levels);
  std::string pooled_input = xb;
  std::string features = stage(xb, "enc_conv0", "enc_lstm0", 0);
  for (int l = 1; l <= levels; ++l) {
    skips[l - 1] = features;
    pooled_input = e.Pool2(pooled_input, "AveragePool");
    features = e.Pool2(features, "MaxPool");
    const std::string name = std::to_string(l);
    features =
        stage(e.Concat({features, pooled_input}, 1), "enc_conv" + name, "enc_lstm" + name, l);
  }
  for (int l = levels - 1; l >= 0; --l) {
    const std::string name = std::to_string(l);
    features = e.ConvTranspose(features, Module<torch::nn::ConvTranspose2dImpl>(root, "up" + name),
                               "up" + name);
    features = stage(e.Concat({features, skips[l]}, 1), "dec_conv" + name, "dec_lstm" + name,
                     levels + 1 + (levels - 1 - l));
  }
  const std::string head =
      e.FromBody(e.Conv(features, Module<torch::nn::Conv2dImpl>(root, "head"), nullptr, "head"));
  const std::string out = e.Crop(head, padded);
  const double scale = norm.depth_scale_m;
  const std::string depth = lo.residual ? e.Add(base, e.Mul(out, e.S(scale)))
                                        : e.Add(e.Mul(out, e.S(scale)), e.S(norm.depth_offset_m));

  DeclareDepthOutputs(b, e, f, depth, mask_input, options, "");
  {
    std::string u = first_level;
    if (mask_input) u = e.Mul(first_level, e.Greater01(f.mask, 0.5));
    b.Output(u, "first_level", kFloat, dims.Of(1),
             "U's depth for the frame, metres (masked as depth is)");
  }
  size_t s = 0;
  for (int k = 0; k < cells; ++k) {
    b.Output(e.FromBody(h_out[k]), states[s].output, kFloat, state_dims(states[s]), "next h");
    ++s;
    b.Output(e.FromBody(c_out[k]), states[s].output, kFloat, state_dims(states[s]), "next c");
    ++s;
  }
  if (lo.previous_inputs) {
    b.Output(e.Add(base, f.zeros), states[s].output, kFloat, state_dims(states[s]),
             "this frame's hole-filled first-level depth");
    ++s;
    b.Output(e.Add(depth, f.zeros), states[s].output, kFloat, state_dims(states[s]),
             "this frame's L output before the clamp");
  }

  std::map<std::string, std::string> meta = BaseMetadata(second.info, options, mask, "stack-step");
  meta["architecture_U"] = UNetOptionsToJson(first.info.architecture).dump();
  meta["architecture_L"] = TemporalUNetOptionsToJson(lo).dump();
  meta["U_weights_fnv1a64"] = first.info.weights_fnv1a64;
  meta["reset_gap_s"] = Json(checked.reset_gap_s()).dump();
  meta["stream"] = "state in/out pairs and the reset rule: the .stream.json side file";
  OnnxExport result;
  result.model = b.Finish(options.opset, PAIRDEPTH_VERSION, meta,
                          "pairdepth stack U -> L, one streaming step; docs/deploy.md");
  result.has_mask_input = mask_input;
  result.parameters = e.parameters();

  Json state = Json::array();
  for (const StateTensor& st : states) {
    Json j{{"input", st.input}, {"output", st.output}, {"init", 0.0}};
    if (st.full_size) {
      j["shape_rule"] = "[N, 1, H, W]";
    } else {
      j["shape_rule"] = "[N, " + std::to_string(st.channels) + ", Hpad/" +
                        std::to_string(st.downsample) + ", Wpad/" + std::to_string(st.downsample) +
                        "]";
      j["channels"] = st.channels;
      j["downsample"] = st.downsample;
    }
    j["full_size"] = st.full_size;
    if (fixed) {
      std::vector<int64_t> dims;
      for (const OnnxDim& d : state_dims(st)) dims.push_back(d.size);
      j["shape"] = dims;
    }
    state.push_back(j);
  }
  result.stream = Json{
      {"format", "pairdepth-onnx-stream"},
      {"version", 1},
      {"frame_inputs", mask_input ? Json{"depth", "color", "mask"} : Json{"depth", "color"}},
      {"outputs", {{"denoised", "L's denoised depth"}, {"first_level", "U's depth"}}},
      {"state", state},
      {"padding",
       {{"multiple", multiple}, {"rule", "Hpad = ceil(H / multiple) * multiple, Wpad likewise"}}},
      {"initial_state", "every state input all zeros"},
      {"reset",
       {{"gap_s", checked.reset_gap_s()},
        {"rule",
         "set every state input to zeros before a frame when it is the stream's first, when "
         "its timestamp is more than gap_s after the previous frame's, when time goes "
         "backwards, or when the frame size changes"}}},
      {"step", "run the model; feed each output <name>_out back as input <name> of the next frame"},
  };
  return result;
}

}  // namespace

OnnxExport BuildOnnxExport(const ExportOptions& options) {
  options.Check();
  std::error_code ec;
  if (!fs::is_directory(options.model, ec)) {
    THROW_INPUT_ERROR << options.model.string() << ": model folder not found";
  }
  if (options.temporal && !IsStackFolder(options.model)) {
    THROW_INPUT_ERROR << options.model.string()
                      << ": --temporal needs a stack folder (U/ and L/, from pairdepth train "
                         "--stage all)";
  }
  OnnxExport out = options.temporal ? ExportStack(options) : ExportSingle(options);
  CheckOnnxModel(out.model, "export of " + options.model.string());
  return out;
}

std::vector<fs::path> WriteOnnxExport(const OnnxExport& exported, const fs::path& out, bool force) {
  std::vector<fs::path> files{out};
  if (!exported.stream.is_null()) files.push_back(StreamSpecPath(out));
  for (const fs::path& file : files) CheckOutputPathFree(file, force);
  // The side file first: a model without its stream spec is unusable, a stale spec beside
  // no model is harmless.
  if (!exported.stream.is_null()) {
    WriteFileAtomic(files[1], exported.stream.dump(2) + "\n", force);
  }
  WriteOnnxModel(exported.model, out, force);
  return files;
}

std::map<std::string, std::vector<int64_t>> OnnxInputShapes(const onnx::ModelProto& model,
                                                            const Json& stream, int64_t batch,
                                                            int64_t height, int64_t width) {
  std::map<std::string, std::vector<int64_t>> shapes;
  std::map<std::string, const Json*> state;
  if (stream.is_object()) {
    for (const Json& s : stream.at("state")) state[s.at("input").get<std::string>()] = &s;
  }
  int64_t multiple = 1;
  if (stream.is_object()) multiple = stream.at("padding").at("multiple").get<int64_t>();
  const int64_t hp = (height + multiple - 1) / multiple * multiple;
  const int64_t wp = (width + multiple - 1) / multiple * multiple;
  for (const onnx::ValueInfoProto& input : model.graph().input()) {
    const std::string& name = input.name();
    const auto it = state.find(name);
    if (it == state.end() || it->second->at("full_size").get<bool>()) {
      const int64_t channels = name == "color" ? 3 : 1;
      shapes[name] = {batch, channels, height, width};
    } else {
      const int64_t d = it->second->at("downsample").get<int64_t>();
      shapes[name] = {batch, it->second->at("channels").get<int64_t>(), hp / d, wp / d};
    }
    const std::vector<int64_t> declared = OnnxValueDims(model, name);
    for (size_t k = 0; k < declared.size() && k < shapes[name].size(); ++k) {
      if (declared[k] >= 0 && declared[k] != shapes[name][k]) {
        THROW_INPUT_ERROR << "the model's input " << name << " is fixed at dimension " << k << " = "
                          << declared[k] << ", not " << shapes[name][k]
                          << " (a fixed-size export takes frames of its own size only)";
      }
    }
  }
  return shapes;
}

}  // namespace pairdepth
