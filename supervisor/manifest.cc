#include "supervisor/manifest.h"

#include "formats/json_rule.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <openssl/evp.h>

#include "estimators/fallback_parameters.h"
#include "supervisor/data_dir.h"
#include "supervisor/run_log.h"
#include "supervisor/version.h"

#ifndef HRSG_BUILD_TYPE
#define HRSG_BUILD_TYPE "unknown"
#endif
#ifndef HRSG_CXX_FLAGS
#define HRSG_CXX_FLAGS "unknown"
#endif
#ifndef HRSG_CXX_COMPILER_ID
#define HRSG_CXX_COMPILER_ID "unknown"
#endif

namespace hrsg::supervisor {
namespace fs = std::filesystem;
using ordered_json = nlohmann::ordered_json;

// ---------------------------------------------------------------- SHA-256

namespace {

/// SHA-256 through OpenSSL's EVP interface (libssl-dev): one streaming
/// digest for a string or a file read in blocks.
class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new()) {
    if (!ctx_ || EVP_DigestInit_ex(ctx_, EVP_sha256(), nullptr) != 1) throw std::runtime_error("SHA-256: OpenSSL init failed");
  }
  ~Sha256() { EVP_MD_CTX_free(ctx_); }
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void Update(const unsigned char* p, std::size_t n) {
    if (n > 0 && EVP_DigestUpdate(ctx_, p, n) != 1) throw std::runtime_error("SHA-256: OpenSSL update failed");
  }
  std::string HexDigest() {
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int len = 0;
    if (EVP_DigestFinal_ex(ctx_, md, &len) != 1) throw std::runtime_error("SHA-256: OpenSSL final failed");
    static const char* hex = "0123456789abcdef";
    std::string out;
    for (unsigned int i = 0; i < len; ++i) {
      out += hex[md[i] >> 4];
      out += hex[md[i] & 0xf];
    }
    return out;
  }

 private:
  EVP_MD_CTX* ctx_;
};

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot open file");
  std::ostringstream os;
  os << in.rdbuf();
  if (in.bad()) throw std::runtime_error(p.string() + ": read error");
  return os.str();
}

/// A double in the manifest: the shortest round-trip decimal as a JSON number,
/// or the string "NaN"/"Infinity"/"-Infinity" (strict JSON either way).
ordered_json Num(double v) {
  if (const char* name = formats::NonFiniteName(v)) return name;
  std::string s;
  formats::AppendNumber(s, v);
  return ordered_json::parse(s);
}

double NumFrom(const ordered_json& j) {
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    if (s == "NaN") return std::numeric_limits<double>::quiet_NaN();
    if (s == "Infinity") return std::numeric_limits<double>::infinity();
    if (s == "-Infinity") return -std::numeric_limits<double>::infinity();
    throw std::runtime_error("manifest: '" + s + "' is not a number");
  }
  return j.get<double>();
}

ordered_json ScheduleJson(const scenarios::Schedule& s) {
  ordered_json a = ordered_json::array();
  for (const auto& b : s.points()) a.push_back(ordered_json::array({Num(b.t_s), Num(b.value)}));
  return a;
}

scenarios::Schedule ScheduleFrom(const ordered_json& a) {
  std::vector<scenarios::Breakpoint> pts;
  for (const auto& p : a) pts.push_back({NumFrom(p.at(0)), NumFrom(p.at(1))});
  return scenarios::Schedule(std::move(pts));
}

/// A [supervisor] spec: the policy and the values, not where they were
/// written (a key moved to another line is the same configuration).
ordered_json SupervisorSpecJson(const scenarios::SupervisorSpec& spec) {
  ordered_json j;
  j["policy"] = spec.policy ? ordered_json(*spec.policy) : ordered_json(nullptr);
  ordered_json v = ordered_json::object();
  for (const auto& [k, x] : spec.values) v[k] = Num(x);
  j["values"] = v;
  return j;
}

scenarios::SupervisorSpec SupervisorSpecFrom(const ordered_json& j) {
  scenarios::SupervisorSpec spec;
  if (j.at("policy").is_string()) spec.policy = j.at("policy").get<std::string>();
  for (const auto& [k, x] : j.at("values").items()) spec.values[k] = NumFrom(x);
  return spec;
}

/// A [fallback] spec: the keys it sets, in the table's order
/// (estimators/fallback_parameters.h; a key left out is absent), a boolean
/// as true or false, a whole number as an integer, a number as Num writes it.
ordered_json FallbackSpecJson(const scenarios::FallbackSpec& f) {
  ordered_json j = ordered_json::object();
  for (const auto& e : estimators::FallbackParameters()) {
    const auto it = f.values.find(e.key.name);
    if (it == f.values.end()) continue;
    const double v = it->second;
    if (e.key.boolean) j[e.key.name] = v != 0.0;
    else if (e.key.integer) j[e.key.name] = std::llround(v);
    else j[e.key.name] = Num(v);
  }
  return j;
}

scenarios::FallbackSpec FallbackSpecFrom(const ordered_json& j) {
  scenarios::FallbackSpec f;
  for (const auto& e : estimators::FallbackParameters()) {
    if (!j.contains(e.key.name)) continue;
    const ordered_json& v = j.at(e.key.name);
    f.values[e.key.name] = v.is_boolean() ? (v.get<bool>() ? 1.0 : 0.0) : NumFrom(v);
  }
  return f;
}

/// Every field of the scenario as loaded.
ordered_json ScenarioJson(const scenarios::Scenario& sc) {
  ordered_json j;
  j["name"] = sc.name;
  j["description"] = sc.description;
  j["duration_s"] = Num(sc.duration_s);
  j["dt_s"] = Num(sc.dt_s);
  j["seed"] = sc.seed;
  j["setpoint_c"] = ScheduleJson(sc.setpoint_c);
  j["exhaust_temp_c"] = ScheduleJson(sc.exhaust_temp_c);
  j["steam_flow_kg_s"] = ScheduleJson(sc.steam_flow_kg_s);
  ordered_json faults = ordered_json::array();
  for (const auto& f : sc.faults) {
    ordered_json fj;
    fj["kind"] = std::string(scenarios::ToString(f.kind));
    fj["start_s"] = Num(f.start_s);
    fj["size"] = Num(f.size);
    fj["ramp_s"] = Num(f.ramp_s);
    fj["end_s"] = Num(f.end_s);
    faults.push_back(fj);
  }
  j["faults"] = faults;
  j["sensors"] = {{"temperature_noise_sd_c", Num(sc.sensors.temperature_noise_sd_c)},
                  {"thermocouple_tau_s", Num(sc.sensors.thermocouple_tau_s)},
                  {"exhaust_noise_sd_c", Num(sc.sensors.exhaust_noise_sd_c)},
                  {"flow_noise_sd_kg_s", Num(sc.sensors.flow_noise_sd_kg_s)}};
  j["kpi"] = {{"from_s", Num(sc.kpi.from_s)}, {"band_c", Num(sc.kpi.band_c)}};
  // Only when set, so that the manifests of scenarios without one keep their hash.
  if (!sc.supervisor.empty()) j["supervisor"] = SupervisorSpecJson(sc.supervisor);
  if (!sc.fallback.empty()) j["fallback"] = FallbackSpecJson(sc.fallback);
  return j;
}

scenarios::Scenario ScenarioFrom(const ordered_json& j, const std::string& source) {
  scenarios::Scenario sc;
  sc.source = source;
  sc.name = j.at("name").get<std::string>();
  sc.description = j.at("description").get<std::string>();
  sc.duration_s = NumFrom(j.at("duration_s"));
  sc.dt_s = NumFrom(j.at("dt_s"));
  sc.seed = j.at("seed").get<std::uint64_t>();
  sc.setpoint_c = ScheduleFrom(j.at("setpoint_c"));
  sc.exhaust_temp_c = ScheduleFrom(j.at("exhaust_temp_c"));
  sc.steam_flow_kg_s = ScheduleFrom(j.at("steam_flow_kg_s"));
  for (const auto& fj : j.at("faults")) {
    scenarios::FaultSpec f;
    const std::string kind = fj.at("kind").get<std::string>();
    if (kind != scenarios::ToString(scenarios::FaultKind::kValveLeak))
      throw std::runtime_error("manifest: fault kind '" + kind + "' cannot be rebuilt without the scenario text");
    f.kind = scenarios::FaultKind::kValveLeak;
    f.start_s = NumFrom(fj.at("start_s"));
    f.size = NumFrom(fj.at("size"));
    f.ramp_s = NumFrom(fj.at("ramp_s"));
    f.end_s = NumFrom(fj.at("end_s"));
    sc.faults.push_back(f);
  }
  const auto& s = j.at("sensors");
  sc.sensors.temperature_noise_sd_c = NumFrom(s.at("temperature_noise_sd_c"));
  sc.sensors.thermocouple_tau_s = NumFrom(s.at("thermocouple_tau_s"));
  sc.sensors.exhaust_noise_sd_c = NumFrom(s.at("exhaust_noise_sd_c"));
  sc.sensors.flow_noise_sd_kg_s = NumFrom(s.at("flow_noise_sd_kg_s"));
  sc.kpi.from_s = NumFrom(j.at("kpi").at("from_s"));
  sc.kpi.band_c = NumFrom(j.at("kpi").at("band_c"));
  if (j.contains("supervisor")) sc.supervisor = SupervisorSpecFrom(j.at("supervisor"));
  if (j.contains("fallback")) sc.fallback = FallbackSpecFrom(j.at("fallback"));
  return sc;
}

std::string SourceDir(const RunOptions& opt) { return DataRoot(opt.source_dir); }

/// The model files of a run, in the configuration: the SHA-256 of each file
/// loaded (null: none, the reduced plant's own model), not its path, so that
/// the same bytes elsewhere (another data directory, a copy) are the same
/// configuration.
ordered_json ModelsConfigJson(const ModelFiles& f) {
  auto one = [](const ModelFile& m) { return m.path.empty() ? ordered_json(nullptr) : ordered_json(FileSha256Hex(m.path)); };
  return {{"reduced_model", one(f.reduced_model)}, {"lstm_model", one(f.lstm_model)}};
}

/// The manifest's record of the model files: path, SHA-256 and where each was
/// named, the files `hrsg rerun` loads again (after checking the SHA-256).
ordered_json ModelsRecordJson(const ModelFiles& f) {
  auto one = [](const ModelFile& m) {
    if (m.path.empty()) return ordered_json(nullptr);
    return ordered_json{{"path", m.path}, {"sha256", FileSha256Hex(m.path)}, {"origin", m.origin}};
  };
  return {{"reduced_model", one(f.reduced_model)}, {"lstm_model", one(f.lstm_model)}};
}

ModelFiles RunModelFiles(const scenarios::Scenario& sc, const RunOptions& opt) {
  return ResolveModelFiles(opt.plant, opt.source_dir, sc.supervisor.models.Overlay(opt.supervisor.models));
}

/// SHA-256 of every regular file under SOURCE/data, by relative path (sorted).
ordered_json DataFiles(const std::string& source_dir) {
  ordered_json a = ordered_json::array();
  const fs::path root = fs::path(source_dir) / "data";
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return a;
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files)
    a.push_back({{"path", fs::relative(f, source_dir).generic_string()}, {"sha256", FileSha256Hex(f)}});
  return a;
}

/// `with_models` false: the configuration as manifests before the model
/// files were recorded had it (their rerun recomputes the same hash).
ordered_json ConfigJson(const scenarios::Scenario& sc, const RunOptions& opt, const std::optional<std::string>& text,
                        bool with_models = true) {
  ordered_json c;
  ordered_json s;
  s["source"] = sc.source;
  s["text"] = text ? ordered_json(*text) : ordered_json(nullptr);
  s["loaded"] = ScenarioJson(sc);
  c["scenario"] = s;
  c["policy"] = opt.policy;
  c["plant"] = opt.plant;
  c["accommodate"] = opt.accommodate;
  c["law"] = {{"u_min_kg_s", Num(opt.law.u_min_kg_s)},
              {"u_max_kg_s", Num(opt.law.u_max_kg_s)},
              {"feedforward_ref_c", Num(opt.law.feedforward_ref_c)}};
  // Only when off (the T20/T21 baseline), so that every other manifest keeps its hash.
  if (!opt.law.anti_windup) c["law"]["anti_windup"] = false;
  if (!opt.supervisor.empty()) c["supervisor"] = SupervisorSpecJson(opt.supervisor);  // the policy file's
  if (!opt.label.empty()) c["label"] = opt.label;  // a comparison variant's; only then, so other hashes stay
  c["data_files"] = DataFiles(SourceDir(opt));
  if (with_models) c["models"] = ModelsConfigJson(RunModelFiles(sc, opt));
  return c;
}

/// The scenario file's text if it is readable and loads into exactly `sc`,
/// but for the seed (`hrsg run --seed`, a sweep): the recorded "loaded"
/// scenario holds the seed used, and a rerun takes it from there.
std::optional<std::string> ScenarioText(const scenarios::Scenario& sc) {
  std::error_code ec;
  if (sc.source.empty() || !fs::is_regular_file(sc.source, ec)) return std::nullopt;
  std::string text;
  try {
    text = ReadAll(sc.source);
    scenarios::Scenario parsed = scenarios::ParseScenario(text, sc.source);
    parsed.seed = sc.seed;
    if (ScenarioJson(parsed) != ScenarioJson(sc)) return std::nullopt;
  } catch (const std::exception&) {
    return std::nullopt;
  }
  return text;
}

}  // namespace

std::string Sha256Hex(std::string_view data) {
  Sha256 h;
  h.Update(reinterpret_cast<const unsigned char*>(data.data()), data.size());
  return h.HexDigest();
}

std::string FileSha256Hex(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open file");
  Sha256 h;
  std::vector<char> buf(1 << 16);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h.Update(reinterpret_cast<const unsigned char*>(buf.data()), static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw std::runtime_error(path.string() + ": read error");
  return h.HexDigest();
}

namespace {
/// The keys every manifest has, in order: format, log format, kind, seed, the
/// configuration and its SHA-256, the build, the source folder.
ordered_json ManifestHead(const char* kind, std::uint64_t seed, const ordered_json& config,
                          const std::string& source_dir) {
  ordered_json m;
  m["format"] = "hrsg-run-manifest/1";
  m["log_format"] = kLogFormat;
  m["kind"] = kind;
  m["master_seed"] = seed;
  m["config_sha256"] = Sha256Hex(formats::DumpJson(config));
  m["config"] = config;
  m["build"] = {{"version", Version()},
                {"commit", SourceCommit()},
                {"compiler_id", HRSG_CXX_COMPILER_ID},
                {"compiler", __VERSION__},
                {"build_type", HRSG_BUILD_TYPE},
                {"cxx_flags", HRSG_CXX_FLAGS}};
  m["source_dir"] = source_dir;
  return m;
}
}  // namespace

std::string RunManifestJson(const scenarios::Scenario& sc, const RunOptions& opt) {
  ordered_json m = ManifestHead("run", sc.seed, ConfigJson(sc, opt, ScenarioText(sc)), SourceDir(opt));
  m["models"] = ModelsRecordJson(RunModelFiles(sc, opt));
  m["rerun"] = "hrsg rerun DIR";
  return formats::DumpJson(m, 2) + "\n";
}

void WriteRunManifest(const scenarios::Scenario& sc, const RunOptions& opt) {
  if (opt.out_dir.empty()) return;
  fs::create_directories(opt.out_dir);
  WriteFileAtomically(fs::path(opt.out_dir) / "manifest.json", RunManifestJson(sc, opt));
}

namespace {

/// The data "SHA-256" of a replay of standard input or a pipe (nothing kept to hash).
constexpr const char* kStdinSha256 = "none (standard input or a pipe)";

std::string ReplaySourceDir(const ReplayOptions& opt) { return DataRoot(opt.source_dir); }

ModelFiles ReplayModelFiles(const ReplayOptions& opt) {
  return ResolveModelFiles(opt.estimator_model, opt.source_dir, opt.supervisor.models);
}

/// The canonical configuration of a replay: the input file (path as given
/// and SHA-256) and every option that can change its outputs.
ordered_json ReplayConfigJson(const std::string& data_path, const std::string& data_sha256, const ReplayOptions& opt,
                              bool with_models = true) {
  ordered_json c;
  c["mode"] = "replay";
  c["data"] = {{"path", data_path}, {"sha256", data_sha256}};
  c["policy"] = opt.policy;
  c["estimator_model"] = opt.estimator_model;
  c["gaps"] = ToString(opt.gaps);
  c["dt_s"] = Num(opt.dt_s);
  // Only when named: the configuration (and its hash) of older replays stays as it was.
  if (opt.time_format != TimeFormat::kAuto) c["time_format"] = ToString(opt.time_format);
  c["dt_tolerance"] = Num(opt.dt_tolerance);
  c["max_hold_steps"] = opt.max_hold_steps;
  c["setpoint_c"] = Num(opt.setpoint_c);
  c["kpi"] = {{"from_s", Num(opt.kpi.from_s)}, {"band_c", Num(opt.kpi.band_c)}};
  ordered_json cols = ordered_json::object();
  for (const auto& [role, name] : opt.columns) cols[role] = name;  // std::map: sorted, so canonical
  c["columns"] = cols;
  c["seed"] = opt.seed;
  if (!opt.supervisor.empty()) c["supervisor"] = SupervisorSpecJson(opt.supervisor);
  if (!opt.fallback.empty()) c["fallback"] = FallbackSpecJson(opt.fallback);
  c["data_files"] = DataFiles(ReplaySourceDir(opt));
  if (with_models) c["models"] = ModelsConfigJson(ReplayModelFiles(opt));
  return c;
}

ReplayOptions ReplayOptionsFrom(const ordered_json& c) {
  ReplayOptions o;
  o.policy = c.at("policy").get<std::string>();
  o.estimator_model = c.at("estimator_model").get<std::string>();
  o.gaps = ParseGapPolicy(c.at("gaps").get<std::string>());
  o.dt_s = NumFrom(c.at("dt_s"));
  if (c.contains("time_format")) o.time_format = ParseTimeFormat(c.at("time_format").get<std::string>());
  o.dt_tolerance = NumFrom(c.at("dt_tolerance"));
  o.max_hold_steps = c.at("max_hold_steps").get<long>();
  o.setpoint_c = NumFrom(c.at("setpoint_c"));
  o.kpi.from_s = NumFrom(c.at("kpi").at("from_s"));
  o.kpi.band_c = NumFrom(c.at("kpi").at("band_c"));
  for (const auto& [role, name] : c.at("columns").items()) o.columns[role] = name.get<std::string>();
  o.seed = c.at("seed").get<std::uint64_t>();
  if (c.contains("supervisor")) o.supervisor = SupervisorSpecFrom(c.at("supervisor"));
  if (c.contains("fallback")) o.fallback = FallbackSpecFrom(c.at("fallback"));
  return o;
}

}  // namespace

std::string ReplayManifestJson(const std::string& data_path, const ReplayOptions& opt) {
  // Standard input or a named pipe cannot be read twice (hashing would eat
  // the rows the replay reads): not hashed, and rerun refuses it.
  std::error_code fec;
  const bool regular = data_path != "-" && fs::is_regular_file(data_path, fec);
  const std::string sha = regular ? FileSha256Hex(data_path) : std::string(kStdinSha256);
  ordered_json m = ManifestHead("replay", opt.seed, ReplayConfigJson(data_path, sha, opt),
                                ReplaySourceDir(opt));
  std::error_code ec;
  m["data_file_absolute"] = fs::absolute(data_path, ec).lexically_normal().string();
  m["models"] = ModelsRecordJson(ReplayModelFiles(opt));
  m["rerun"] = "hrsg rerun DIR";
  return formats::DumpJson(m, 2) + "\n";
}

void WriteReplayManifest(const std::string& data_path, const ReplayOptions& opt) {
  if (opt.out_dir.empty()) return;
  fs::create_directories(opt.out_dir);
  WriteFileAtomically(fs::path(opt.out_dir) / "manifest.json", ReplayManifestJson(data_path, opt));
}

// ---------------------------------------------------------------- compare

namespace {

std::vector<std::string> SplitLine(const std::string& line) {
  std::vector<std::string> f(1);
  bool q = false;
  for (char c : line) {
    if (c == '"') q = !q;
    if (c == ',' && !q) f.emplace_back();
    else f.back() += c;
  }
  return f;
}

std::vector<std::string> Lines(const std::string& s) {
  std::vector<std::string> out;
  std::size_t b = 0;
  while (b < s.size()) {
    std::size_t e = s.find('\n', b);
    if (e == std::string::npos) e = s.size();
    out.push_back(s.substr(b, e - b));
    b = e + 1;
  }
  return out;
}

std::string Short(const std::string& s) { return s.size() > 80 ? s.substr(0, 80) + "..." : s; }

}  // namespace

LogComparison CompareLogFiles(const fs::path& a, const fs::path& b) {
  LogComparison c;
  const std::string ta = ReadAll(a), tb = ReadAll(b);
  c.sha_a = Sha256Hex(ta);
  c.sha_b = Sha256Hex(tb);
  c.same = c.sha_a == c.sha_b;
  if (c.same) return c;
  const auto la = Lines(ta), lb = Lines(tb);
  const std::vector<std::string> header = la.empty() ? std::vector<std::string>{} : SplitLine(la[0]);
  for (std::size_t i = 0; i < std::max(la.size(), lb.size()); ++i) {
    const std::string x = i < la.size() ? la[i] : "<end of file>", y = i < lb.size() ? lb[i] : "<end of file>";
    if (x == y) continue;
    c.line = i + 1;
    const auto fa = SplitLine(x), fb = SplitLine(y);
    if (i > 0 && !header.empty() && header[0] == "seq" && !fa.empty()) c.seq = fa[0];
    if (fa.size() == fb.size() && fa.size() == header.size()) {
      for (std::size_t k = 0; k < fa.size(); ++k)
        if (fa[k] != fb[k]) {
          c.column = header[k];
          c.a = Short(fa[k]);
          c.b = Short(fb[k]);
          break;
        }
    } else {
      c.a = Short(x);
      c.b = Short(y);
    }
    break;
  }
  return c;
}

// ---------------------------------------------------------------- rerun

namespace {

fs::path LogOf(const fs::path& dir, const char* name) {
  std::error_code ec;
  if (fs::exists(dir / name, ec)) return dir / name;
  return dir / (std::string(name) + ".partial");
}

}  // namespace

namespace {

/// The model files a manifest recorded, each checked against its SHA-256:
/// the rerun loads exactly these (as the paths the run was given). A file
/// missing or changed is refused even with --force: other model bytes cannot
/// reproduce the run. A manifest from before the record (no "models"): the
/// data directory's shipped files, as then (an empty spec).
scenarios::ModelsSpec RecordedModels(const ordered_json& m, const fs::path& mpath) {
  scenarios::ModelsSpec spec;
  if (!m.contains("models")) return spec;
  auto one = [&](const char* key, std::optional<std::string>& path, std::string& where) {
    const ordered_json& r = m.at("models").at(key);
    if (r.is_null()) return;
    const std::string p = r.at("path").get<std::string>(), sha = r.at("sha256").get<std::string>();
    std::error_code ec;
    if (!fs::is_regular_file(p, ec))
      throw std::runtime_error(mpath.string() + ": the run's " + key + " file " + p + " is missing (recorded SHA-256 " +
                               sha + "); rerun refused");
    const std::string now = FileSha256Hex(p);
    if (now != sha)
      throw std::runtime_error(std::string(key) + " file " + p + " changed since the run: SHA-256 now " + now +
                               ", recorded " + sha + " in " + mpath.string() +
                               "; rerun refused (another model cannot reproduce it)");
    path = p;
    where = mpath.string() + " (models." + key + ")";
  };
  one("reduced_model", spec.reduced_model, spec.reduced_model_where);
  one("lstm_model", spec.lstm_model, spec.lstm_model_where);
  return spec;
}

/// A replay's rerun: the data file checked against its recorded SHA-256, the
/// options rebuilt from the manifest, the replay run again into `out`.
void RerunReplay(const ordered_json& m, const fs::path& mpath, const fs::path& out, bool force, RerunReport& r) {
  const ordered_json& c = m.at("config");
  const std::string path = c.at("data").at("path").get<std::string>();
  const std::string sha = c.at("data").at("sha256").get<std::string>();
  if (sha == kStdinSha256)
    throw std::runtime_error(mpath.string() + ": the replay read " + (path == "-" ? "standard input" : path) +
                             ", a stream that was not kept; rerun refused");
  // The path as given (the replay's events cite it); else the absolute path
  // recorded beside it (a rerun from another working directory).
  std::string use = path;
  std::error_code ec;
  if (!fs::is_regular_file(use, ec) && m.contains("data_file_absolute")) {
    const std::string abs = m.at("data_file_absolute").get<std::string>();
    if (fs::is_regular_file(abs, ec)) use = abs;
  }
  if (!fs::is_regular_file(use, ec))
    throw std::runtime_error(mpath.string() + ": the replay's data file " + path + " is missing (recorded SHA-256 " +
                             sha + "); rerun refused");
  const std::string now = FileSha256Hex(use);
  if (now != sha)
    throw std::runtime_error("data file " + use + " changed since the replay: SHA-256 now " + now + ", recorded " +
                             sha + " in " + mpath.string() + "; rerun refused (other data cannot reproduce it)");
  r.data_file = use;
  ReplayOptions opt = ReplayOptionsFrom(c);
  opt.supervisor.models = RecordedModels(m, mpath);
  r.config_sha256_now = Sha256Hex(formats::DumpJson(ReplayConfigJson(path, now, opt, c.contains("models"))));
  if (r.config_sha256_now != r.config_sha256 && !force) {
    std::string changed;
    if (DataFiles(ReplaySourceDir(opt)) != c.at("data_files")) changed = " (files under data/ differ from the recorded SHA-256s)";
    throw std::runtime_error("the replay configuration rebuilt from the current tree has SHA-256 " +
                             r.config_sha256_now + ", the replay had " + r.config_sha256 + changed +
                             "; --force reruns anyway");
  }
  opt.out_dir = out.string();
  ReplayRecording(use, opt);
}

}  // namespace

RerunReport Rerun(const fs::path& dir, const fs::path& out, bool force) {
  const fs::path mpath = dir / "manifest.json";
  ordered_json m;
  try {
    m = ordered_json::parse(ReadAll(mpath));
  } catch (const ordered_json::exception& e) {
    throw std::runtime_error(mpath.string() + ": not valid JSON: " + e.what());
  }
  RerunReport r;
  r.original = dir;
  r.rerun = out;
  try {
    if (m.at("format") != "hrsg-run-manifest/1")
      throw std::runtime_error("unknown format " + m.at("format").dump());
    r.kind = m.value("kind", std::string("run"));
    r.log_format = m.value("log_format", std::string("hrsg-run-log/1"));
    const ordered_json& c = m.at("config");
    r.config_sha256 = m.at("config_sha256").get<std::string>();
    if (Sha256Hex(formats::DumpJson(c)) != r.config_sha256)
      throw std::runtime_error("config_sha256 does not match the recorded config (the manifest was edited)");
    if (r.kind == "replay") {
      RerunReplay(m, mpath, out, force, r);
    } else if (r.kind == "shadow") {
      // Live data (hrsg shadow, live/shadow.h) was read once and is gone.
      throw std::runtime_error(mpath.string() + ": a shadow run of live data cannot be rerun; its record can be " +
                               "replayed: hrsg replay " + (dir / "timeseries.csv").string() +
                               " --out OUT (a rotated record is timeseries.csv, timeseries.1.csv, ...: hrsg log-check " +
                               dir.string() + " lists them)");
    } else if (r.kind != "run") {
      throw std::runtime_error("unknown manifest kind '" + r.kind + "' (known: run, replay, shadow)");
    } else {
      const ordered_json& s = c.at("scenario");
      const std::string source = s.at("source").get<std::string>();
      scenarios::Scenario sc = s.at("text").is_string()
                                   ? scenarios::ParseScenario(s.at("text").get<std::string>(), source)
                                   : ScenarioFrom(s.at("loaded"), source);
      sc.seed = s.at("loaded").at("seed").get<std::uint64_t>();  // the text's, or the one given in its place
      if (ScenarioJson(sc) != s.at("loaded"))
        throw std::runtime_error("the recorded scenario text no longer loads into the recorded scenario (loader changed)");
      RunOptions opt;
      opt.policy = c.at("policy").get<std::string>();
      opt.plant = c.at("plant").get<std::string>();
      opt.accommodate = c.at("accommodate").get<bool>();
      opt.law.u_min_kg_s = NumFrom(c.at("law").at("u_min_kg_s"));
      opt.law.u_max_kg_s = NumFrom(c.at("law").at("u_max_kg_s"));
      opt.law.feedforward_ref_c = NumFrom(c.at("law").at("feedforward_ref_c"));
      opt.law.anti_windup = c.at("law").value("anti_windup", true);
      if (c.contains("supervisor")) opt.supervisor = SupervisorSpecFrom(c.at("supervisor"));
      if (c.contains("label")) opt.label = c.at("label").get<std::string>();
      opt.supervisor.models = RecordedModels(m, mpath);  // over the scenario's [models]: the files the run loaded
      opt.out_dir = out.string();
      const std::optional<std::string> text =
          s.at("text").is_string() ? std::optional<std::string>(s.at("text").get<std::string>()) : std::nullopt;
      r.config_sha256_now = Sha256Hex(formats::DumpJson(ConfigJson(sc, opt, text, c.contains("models"))));
      if (r.config_sha256_now != r.config_sha256 && !force) {
        std::string changed;
        const ordered_json now = DataFiles(SourceDir(opt));
        if (now != c.at("data_files")) changed = " (files under data/ differ from the recorded SHA-256s)";
        throw std::runtime_error("the configuration rebuilt from the current tree has SHA-256 " + r.config_sha256_now +
                                 ", the run had " + r.config_sha256 + changed + "; --force reruns anyway");
      }
      RunScenario(sc, opt);
    }
  } catch (const ordered_json::exception& e) {
    throw std::runtime_error(mpath.string() + ": " + e.what());
  }
  r.timeseries = CompareLogFiles(LogOf(dir, "timeseries.csv"), out / "timeseries.csv");
  r.events = CompareLogFiles(LogOf(dir, "events.csv"), out / "events.csv");
  return r;
}

std::string FormatRerun(const RerunReport& r) {
  std::ostringstream os;
  os << (r.kind == "replay" ? "rerun of the replay " : "rerun of ") << r.original.string() << " into "
     << r.rerun.string() << "\n";
  if (!r.data_file.empty()) os << "  data file " << r.data_file << ": SHA-256 as recorded\n";
  os << "  config sha256 " << r.config_sha256 << (r.config_sha256 == r.config_sha256_now ? " (same now)" : " (DIFFERS now: " + r.config_sha256_now + ")") << "\n";
  os << "  log format " << r.log_format
     << (r.log_format == kLogFormat ? " (same now)"
                                    : std::string(" (DIFFERS now: ") + kLogFormat +
                                          "; logs written by another format differ by construction, docs/logging.md "
                                          "\"Format versions\")")
     << "\n";
  for (const auto& entry : {std::pair{"timeseries.csv", &r.timeseries}, std::pair{"events.csv", &r.events}}) {
    const char* name = entry.first;
    const LogComparison* c = entry.second;
    os << "  " << name << ": " << (c->same ? "MATCH" : "DIFFER") << " sha256 " << c->sha_a;
    if (!c->same) {
      os << " vs " << c->sha_b << "; first difference at line " << c->line;
      if (!c->seq.empty()) os << " (seq " << c->seq << ")";
      if (!c->column.empty()) os << ", column '" << c->column << "'";
      os << ": '" << c->a << "' vs '" << c->b << "'";
    }
    os << "\n";
  }
  return os.str();
}

const formats::OutputSpec& RerunOutputs() {
  static const formats::OutputSpec spec{
      .command = "rerun", .includes = {&RunFolderOutputs()}, .nested = true};
  return spec;
}

}  // namespace hrsg::supervisor
