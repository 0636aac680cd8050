#pragma once
/// @file The file a fixed-gain tuner reads its gains from (data/models/pi_tuned.toml,
/// written by `hrsg tune-pi`, studies/pi_tuning.h): a [gains] table with kp
/// [kg/s per degC], ki [kg/s per degC s] and kff [kg/s per degC of T_in - r].

#include <string>

#include "tuners/gains.h"

namespace hrsg::tuners {

/// The gains of a pi_tuned.toml ([gains] kp, ki, kff, each a finite number
/// inside the default GainEnvelope, no other key in the table).
/// @throws std::runtime_error naming the file and the key.
Gains LoadPiTunedGains(const std::string& path);

}  // namespace hrsg::tuners
