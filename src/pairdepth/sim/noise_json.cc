#include "pairdepth/sim/noise_json.h"

#include <algorithm>
#include <type_traits>
#include <vector>

#include "pairdepth/util/check.h"

namespace pairdepth {

namespace {

// The fields of LqDepthNoiseOptions by their JSON names (the one list both directions use).
template <typename F>
void ForEachLqNoiseField(LqDepthNoiseOptions* o, F&& f) {
  f("sigma0_m", &o->sigma0_m);
  f("sigma2_per_m", &o->sigma2_per_m);
  f("lowfreq_ratio", &o->lowfreq_ratio);
  f("lowfreq_cell_px", &o->lowfreq_cell_px);
  f("lowfreq_temporal_share", &o->lowfreq_temporal_share);
  f("baseline_m", &o->baseline_m);
  f("subpixel", &o->subpixel);
  f("disparity_offset_px", &o->disparity_offset_px);
  f("edge_jump_m", &o->edge_jump_m);
  f("shadow_band_px", &o->shadow_band_px);
  f("edge_dropout", &o->edge_dropout);
  f("dark_albedo", &o->dark_albedo);
  f("dark_dropout", &o->dark_dropout);
  f("grazing_cos", &o->grazing_cos);
  f("grazing_dropout", &o->grazing_dropout);
  f("range_falloff_m", &o->range_falloff_m);
  f("max_range_m", &o->max_range_m);
  f("min_range_m", &o->min_range_m);
}
}  // namespace

Json LqNoiseToJson(const LqDepthNoiseOptions& options) {
  LqDepthNoiseOptions o = options;
  Json out = Json::object();
  ForEachLqNoiseField(&o, [&](const char* key, auto* value) { out[key] = *value; });
  return out;
}

LqDepthNoiseOptions LqNoiseFromJson(const Json& json, const std::string& name,
                                    LqDepthNoiseOptions base) {
  const JsonField root(name, &json);
  if (!json.is_object()) root.Fail("LQ noise parameters must be a JSON object");
  std::vector<std::string> keys;
  ForEachLqNoiseField(&base, [&](const char* key, auto*) { keys.push_back(key); });
  for (const auto& item : json.items()) {
    if (std::find(keys.begin(), keys.end(), item.key()) == keys.end()) {
      std::string expected;
      for (const std::string& key : keys) expected += (expected.empty() ? "" : ", ") + key;
      THROW_INPUT_ERROR << name << ": unknown LQ noise parameter \"" << item.key()
                        << "\" (expected one of " << expected << ")";
    }
  }
  ForEachLqNoiseField(&base, [&](const char* key, auto* value) {
    if (!root.Has(key)) return;
    if constexpr (std::is_same_v<std::remove_pointer_t<decltype(value)>, int>) {
      const long long v = root[key].Integer();
      if (v < 0 || v > 10000) root[key].Fail("must be in [0, 10000]");
      *value = static_cast<int>(v);
    } else {
      *value = root[key].FiniteDouble();
    }
  });
  try {
    base.Check();
  } catch (const InputError& e) {
    THROW_INPUT_ERROR << name << ": " << e.what();
  }
  return base;
}

Json HqNoiseToJson(const HqDepthNoiseOptions& o) {
  return {{"scale", o.scale},
          {"edge_jump_m", o.edge_jump_m},
          {"flying_pixel_share", o.flying_pixel_share},
          {"min_range_m", o.min_range_m},
          {"max_range_m", o.max_range_m},
          {"grazing_cos", o.grazing_cos}};
}

Json ColorSensorToJson(const ColorSensorOptions& o) {
  return {{"exposure", o.exposure},
          {"white_balance_bgr", {o.white_balance[0], o.white_balance[1], o.white_balance[2]}},
          {"gamma", o.gamma},
          {"read_noise_dn", o.read_noise_dn},
          {"shot_noise_dn", o.shot_noise_dn},
          {"vignetting", o.vignetting}};
}

}  // namespace pairdepth
