// Tuning specs from files: the protobuf JSON mapping of sltune.v1.TuningSpec
// (field names as in tuner.proto or lowerCamelCase), so a spec file reads like
// the API and an error names the field.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "sltune/v1/tuner.pb.h"

namespace sltune::client {

// Throws CommandError(kInvalid) with protobuf's message, which names the
// field ("learning_rat": unknown field; "iterations": invalid value), prefixed
// by `source`.
v1::TuningSpec ParseTuningSpecJson(const std::string& text, const std::string& source);

// The TuningSpec fields in proto order ("num_patterns", ...), from their rows
// (core/tuning_fields.h): `sltune start` offers one flag per row
// ("--num-patterns"), so a field added to the API gets its flag with its row.
std::vector<std::string> TuningSpecFieldNames();
// Sets one field from flag text: numbers, true/false, an enum by its short
// name ("adam") or full name. Throws CommandError(kUsage) naming the flag.
// Ranges are the daemon's to check (it names the field and range).
void SetTuningSpecField(v1::TuningSpec* spec, const std::string& field, const std::string& value);

// The CLI11 option names of a field's flag: "--num-patterns"; a row with a
// flag_alias also answers to it ("--capture-rate-hz,--capture-rate").
std::string SpecFlagNames(const std::string& field);
// A penalty "table:FILE.json" (a file on this, the client's, side) becomes
// penalty "table" with the file's PenaltyTable (its proto3 JSON mapping:
// {"offsets": [...], "values": [...], "default": 1}): the daemon never opens a
// file a client names. Other penalties are left alone.
void ReadLocalPenaltyTable(v1::TuningSpec* spec);
// Whether a TuningSpec field is a bool (its flag may be given bare: --until-converged).
bool IsBoolSpecField(const std::string& field);
// `sltune start --from`: an existing pattern file (PatternsFromJson, sent by
// value), else SESSION[:CHECKPOINT] with CHECKPOINT an id ("c-00000300") or an
// iteration ("300"). Throws CommandError(kUsage) on an empty part.
v1::WarmStart WarmStartFrom(const std::string& from);
// Help of each TuningSpec field's flag ("K, default 4, [2, 32]"), formatted
// from its row (core::TuningField::HelpText).
const std::map<std::string, std::string>& SpecFlagHelp();

// The spec of the session `sltune demo` tunes: the paper's settings shortened
// to `iterations`, a larger learning rate (0.005) decayed three times, held-out
// metrics six times. tests/bench/session_bench.cc measures the same session.
v1::TuningSpec DemoTuningSpec(int iterations, std::uint64_t seed);

// The expected cost of a spec (EstimateCost, Session.expected_cost) on one line:
// "expected: 6796 captures (training 4000, Jacobian 1876, ground truth 920),
// 7.6 rig minutes at 15 Hz, ~0.9 min compute (estimate)", and, when the budget
// changed the schedule, a second line "budget: ..." .
std::string FormatCostEstimate(const v1::CostEstimate& cost);

// A message as one JSON object in the proto3 mapping, with the proto's field
// names and every field printed (so scripts can rely on the keys).
std::string ToJson(const google::protobuf::Message& message, bool pretty = false);
// The inverse (for DecoderWeights files); throws CommandError(kInvalid).
void FromJson(const std::string& text, const std::string& source, google::protobuf::Message* message);

}  // namespace sltune::client
