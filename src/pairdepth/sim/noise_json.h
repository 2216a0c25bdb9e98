#pragma once
// The sensor models' parameters (sim/noise.h) as JSON: the "noise" and "color_sensor"
// objects of a simulated take's truth.json, and --lq-noise's overrides.

#include <string>

#include "pairdepth/sim/noise.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

// The LQ noise model's parameters as JSON: the "noise" object of truth.json's "lq".
Json LqNoiseToJson(const LqDepthNoiseOptions& options);
// `base` with the keys of a JSON object overridden; an unknown key, a value that is not a
// number or one out of its range is an InputError naming `name` and the key.
LqDepthNoiseOptions LqNoiseFromJson(const Json& json, const std::string& name,
                                    LqDepthNoiseOptions base = {});

// The HQ depth noise and a colour sensor's parameters, as truth.json records them.
Json HqNoiseToJson(const HqDepthNoiseOptions& options);
Json ColorSensorToJson(const ColorSensorOptions& options);

}  // namespace pairdepth
