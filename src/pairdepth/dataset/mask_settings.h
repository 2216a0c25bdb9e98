#pragma once
// Which foreground mask a model was trained with, so that inference makes the same one.
// The trainer copies it from the dataset manifest's build options into model.json's
// "training" section as
//
//   "mask": {"source": "none" | "range" | "folder", "min_m": 0.3, "max_m": 2.5,
//            "close_radius_px": 3}
//
// and `pairdepth denoise` reads it back (min_m, max_m and close_radius_px matter for
// "range" only but are always written).

#include "pairdepth/dataset/masks.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct MaskSettings {
  MaskSource source = MaskSource::kNone;
  DepthRangeMaskOptions range;  // for MaskSource::kRange
  bool operator==(const MaskSettings& other) const;
};

// {"source", "min_m", "max_m", "close_radius_px"}.
Json MaskSettingsToJson(const MaskSettings& settings);
// Parses that object; InputError "<file>: <path>.<field>: <problem>" (range checked too).
MaskSettings MaskSettingsFromJson(const JsonField& field);
// From a dataset manifest's "options" (BuildDatasetOptions::ToJson: mask_source,
// mask_range_m [min, max], mask_close_radius_px).
MaskSettings MaskSettingsFromDatasetOptions(const JsonField& options);

}  // namespace pairdepth
