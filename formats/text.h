#pragma once
/// @file The text rules every file hrsg writes follows (docs/logging.md
/// "Record format", reliability test T37): how a number is written, how a
/// string is quoted in CSV and in JSON. One home, so that the run logs, the
/// event evidence, the study summaries and the model files cannot drift apart.
///
/// Numbers: the shortest decimal that round-trips (std::to_chars), so one run
/// gives the same bytes on every build; NaN, +Inf and -Inf are the tokens
/// `NaN`, `Infinity`, `-Infinity` (NonFiniteName()), in CSV bare and in JSON
/// as strings. JSON for nlohmann values (the number rule applied to a whole
/// tree) is in formats/json_rule.h; event evidence in formats/evidence.h.

#include <string>
#include <string_view>

namespace hrsg::formats {

/// "NaN", "Infinity" or "-Infinity" for a non-finite v; nullptr if v is finite.
const char* NonFiniteName(double v);

/// Appends v as a CSV cell: the shortest round-trip decimal, or NonFiniteName(v).
void AppendNumber(std::string& out, double v);

/// Appends s as one RFC 4180 field: as is, unless it holds `,`, `"`, CR or LF;
/// then double-quoted with every `"` doubled.
void AppendCsvField(std::string& out, std::string_view s);
/// s as one RFC 4180 field (AppendCsvField into an empty string).
std::string CsvField(std::string_view s);

/// s as a JSON string literal (quotes included): `"` and `\` escaped, the
/// control characters U+0000-U+001F as \b \f \n \r \t or \u00XX, and every
/// byte sequence that is not valid UTF-8 replaced by U+FFFD, so the result
/// always passes a strict parser (tuner messages and file names are not
/// trusted to be text).
std::string JsonString(std::string_view s);

/// `s` without the spaces and tabs at either end ("" if it has nothing else):
/// list items of the command line, cells of the tables the tests and studies
/// read back.
std::string TrimBlanks(std::string_view s);

}  // namespace hrsg::formats
