// MaskSettings <-> JSON (model.json's training.mask, the dataset manifest's options).

#include "pairdepth/dataset/mask_settings.h"

#include "pairdepth/util/check.h"

namespace pairdepth {

namespace {

MaskSource ParseSourceField(const JsonField& field) {
  const std::string name = field.String();
  try {
    return ParseMaskSource(name);
  } catch (const InputError&) {
    field.Fail("must be \"none\", \"range\" or \"folder\", got \"" + name + "\"");
  }
}

void CheckRange(const JsonField& field, const DepthRangeMaskOptions& range) {
  try {
    range.Check();
  } catch (const InputError& error) {
    field.Fail(error.what());
  }
}

int RadiusField(const JsonField& field) {
  const long long radius = field.Integer();
  if (radius < 0 || radius > 1000)
    field.Fail("must be in [0, 1000], got " + std::to_string(radius));
  return static_cast<int>(radius);
}

}  // namespace

bool MaskSettings::operator==(const MaskSettings& other) const {
  return source == other.source && range.min_m == other.range.min_m &&
         range.max_m == other.range.max_m && range.close_radius_px == other.range.close_radius_px;
}

Json MaskSettingsToJson(const MaskSettings& settings) {
  return {{"source", MaskSourceName(settings.source)},
          {"min_m", settings.range.min_m},
          {"max_m", settings.range.max_m},
          {"close_radius_px", settings.range.close_radius_px}};
}

MaskSettings MaskSettingsFromJson(const JsonField& field) {
  MaskSettings settings;
  settings.source = ParseSourceField(field["source"]);
  if (field.Has("min_m")) settings.range.min_m = field["min_m"].FiniteDouble();
  if (field.Has("max_m")) settings.range.max_m = field["max_m"].FiniteDouble();
  if (field.Has("close_radius_px")) {
    settings.range.close_radius_px = RadiusField(field["close_radius_px"]);
  }
  CheckRange(field, settings.range);
  return settings;
}

MaskSettings MaskSettingsFromDatasetOptions(const JsonField& options) {
  MaskSettings settings;
  settings.source = ParseSourceField(options["mask_source"]);
  if (options.Has("mask_range_m")) {
    const std::vector<double> range = options["mask_range_m"].FiniteDoubleArray(2);
    settings.range.min_m = range[0];
    settings.range.max_m = range[1];
  }
  if (options.Has("mask_close_radius_px")) {
    settings.range.close_radius_px = RadiusField(options["mask_close_radius_px"]);
  }
  CheckRange(options, settings.range);
  return settings;
}

}  // namespace pairdepth
