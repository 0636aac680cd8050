#pragma once
/// @file Transitional: the JSON number rule now lives in formats/json_rule.h.
/// Only supervisor/supervisor.cc still includes this name; it goes when that
/// file's evidence moves to formats::Evidence (issue 21).
#include "formats/json_rule.h"

namespace hrsg::supervisor {
using formats::DoubleFromJson;
using formats::NumberJson;
using formats::StringifyNonFinite;
}  // namespace hrsg::supervisor
