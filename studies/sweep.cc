#include "studies/sweep.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "formats/json_rule.h"
#include "formats/text.h"
#include "studies/report_common.h"
#include "supervisor/run_log.h"

namespace hrsg::studies {

namespace {

std::uint64_t ParseSeed(std::string_view token, std::string_view item) {
  std::uint64_t v = 0;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, v);
  if (token.empty() || ec != std::errc() || ptr != end || v >= scenarios::kSeedLimit)
    throw std::invalid_argument("--seeds: '" + std::string(item) + "' is not a seed or a range A-B of seeds " +
                                "(decimal integers in [0, 2^63))");
  return v;
}

double Nan() { return std::numeric_limits<double>::quiet_NaN(); }

nlohmann::ordered_json SpreadJson(const Spread& s) {
  return {{"n", s.n}, {"nonfinite", s.nonfinite}, {"median", s.median}, {"mean", s.mean}, {"sd", s.sd}, {"min", s.min}, {"max", s.max}};
}

nlohmann::ordered_json PairedJson(const Paired& p) {
  return {{"n", p.n},           {"lower", p.lower},     {"ties", p.ties},
          {"higher", p.higher}, {"mean_diff", p.mean_diff}, {"sd_diff", p.sd_diff},
          {"sign_test_p", p.sign_test_p}};
}

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "n/a";
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(digits);
  os << v;
  return os.str();
}

std::string MeanSd(double mean, double sd, int digits) {
  return Fixed(mean, digits) + " ± " + Fixed(sd, digits);
}

std::string SignedMeanSd(double mean, double sd, int digits) {
  std::string m = Fixed(mean, digits);
  if (std::isfinite(mean) && mean >= 0.0) m = "+" + m;
  return m + " ± " + Fixed(sd, digits);
}

std::string PValue(double p) {
  if (!std::isfinite(p)) return "n/a";
  if (p < 0.001) return "< 0.001";
  return Fixed(p, 3);
}

void CheckBaseline(const std::string& baseline, const std::vector<std::string>& policies) {
  if (!baseline.empty() && std::find(policies.begin(), policies.end(), baseline) == policies.end())
    throw std::invalid_argument("--baseline: '" + baseline + "' is not one of the compared policies");
}

}  // namespace

std::vector<std::uint64_t> ParseSeedList(const std::string& spec) {
  std::vector<std::uint64_t> seeds;
  std::set<std::uint64_t> seen;
  if (formats::TrimBlanks(spec).empty()) throw std::invalid_argument("--seeds: empty list (expected e.g. 1-12 or 3,7,40-42)");
  std::string_view rest(spec);
  while (true) {
    const auto comma = rest.find(',');
    const std::string item = formats::TrimBlanks(rest.substr(0, comma));
    if (item.empty()) throw std::invalid_argument("--seeds: empty item in '" + spec + "'");
    const auto dash = item.find('-', 1);  // not a leading sign: "-3" is caught as not a number
    std::uint64_t a = 0, b = 0;
    if (dash == std::string::npos) {
      a = b = ParseSeed(item, item);
    } else {
      a = ParseSeed(formats::TrimBlanks(std::string_view(item).substr(0, dash)), item);
      b = ParseSeed(formats::TrimBlanks(std::string_view(item).substr(dash + 1)), item);
      if (a > b) throw std::invalid_argument("--seeds: range '" + item + "' runs backwards (expected A-B with A <= B)");
    }
    if (b - a >= kMaxSweepSeeds || seeds.size() + (b - a + 1) > kMaxSweepSeeds)
      throw std::invalid_argument("--seeds: more than " + std::to_string(kMaxSweepSeeds) + " seeds (at '" + item +
                                  "')");
    for (std::uint64_t s = a;; ++s) {
      if (!seen.insert(s).second)
        throw std::invalid_argument("--seeds: seed " + std::to_string(s) + " is listed twice (in '" + item + "')");
      seeds.push_back(s);
      if (s == b) break;
    }
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  return seeds;
}

std::string FormatSeedList(const std::vector<std::uint64_t>& seeds) {
  std::string out;
  for (size_t i = 0; i < seeds.size();) {
    size_t j = i;
    while (j + 1 < seeds.size() && seeds[j + 1] == seeds[j] + 1) ++j;
    if (!out.empty()) out += ',';
    out += std::to_string(seeds[i]);
    if (j > i) {
      out += j == i + 1 ? ',' : '-';
      out += std::to_string(seeds[j]);
    }
    i = j + 1;
  }
  return out;
}

Spread SpreadOf(std::vector<double> v) {
  Spread s;
  // std::sort needs a strict weak order, which NaN breaks: keep the finite values only.
  const auto finite_end = std::partition(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
  s.nonfinite = static_cast<int>(v.end() - finite_end);
  v.erase(finite_end, v.end());
  s.n = static_cast<int>(v.size());
  if (v.empty()) {
    s.median = s.mean = s.sd = s.min = s.max = Nan();
    return s;
  }
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  s.median = n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  s.min = v.front();
  s.max = v.back();
  double mean = 0.0, m2 = 0.0;  // Welford
  for (size_t i = 0; i < n; ++i) {
    const double d = v[i] - mean;
    mean += d / static_cast<double>(i + 1);
    m2 += d * (v[i] - mean);
  }
  s.mean = mean;
  s.sd = n >= 2 ? std::sqrt(m2 / static_cast<double>(n - 1)) : Nan();
  return s;
}

double SignTestP(int lower, int higher) {
  if (lower < 0 || higher < 0) throw std::invalid_argument("SignTestP: negative count");
  const int m = lower + higher;
  if (m == 0) return 1.0;
  const int k = std::min(lower, higher);
  // P(X <= k) for X ~ Binomial(m, 1/2), summed in log space (m may be large).
  const double log_half_m = -static_cast<double>(m) * std::log(2.0);
  const double lg_m1 = std::lgamma(static_cast<double>(m) + 1.0);
  double cdf = 0.0;
  for (int i = 0; i <= k; ++i)
    cdf += std::exp(lg_m1 - std::lgamma(i + 1.0) - std::lgamma(static_cast<double>(m - i) + 1.0) + log_half_m);
  return std::min(1.0, 2.0 * cdf);
}

Paired PairedOf(const std::vector<double>& policy, const std::vector<double>& baseline) {
  if (policy.size() != baseline.size()) throw std::invalid_argument("PairedOf: series of different lengths");
  Paired p;
  std::vector<double> diff(policy.size());
  for (size_t i = 0; i < policy.size(); ++i) {
    diff[i] = policy[i] - baseline[i];
    if (diff[i] < 0.0) ++p.lower;
    else if (diff[i] > 0.0) ++p.higher;
    else if (diff[i] == 0.0) ++p.ties;  // a NaN difference is counted in none
  }
  const Spread s = SpreadOf(diff);
  p.n = s.n;
  p.mean_diff = s.mean;
  p.sd_diff = s.sd;
  p.sign_test_p = SignTestP(p.lower, p.higher);
  return p;
}

SweepResult SweepStatistics(std::vector<supervisor::RunResult> runs, const std::vector<std::uint64_t>& seeds,
                            const std::vector<std::string>& scenarios, const std::vector<std::string>& policies,
                            const std::string& baseline) {
  CheckBaseline(baseline, policies);
  std::map<std::tuple<std::string, std::string, std::uint64_t>, const supervisor::RunResult*> index;
  for (const auto& r : runs)
    if (!index.emplace(std::make_tuple(r.scenario, r.policy, r.seed), &r).second)
      throw std::invalid_argument("sweep: two runs of " + r.scenario + " / " + r.policy + " with seed " +
                                  std::to_string(r.seed));
  auto series = [&](const std::string& sc, const std::string& po, auto kpi) {
    std::vector<double> v;
    for (const auto seed : seeds) {
      const auto it = index.find({sc, po, seed});
      if (it == index.end())
        throw std::invalid_argument("sweep: no run of " + sc + " / " + po + " with seed " + std::to_string(seed));
      v.push_back(kpi(*it->second));
    }
    return v;
  };
  const auto iae = [](const supervisor::RunResult& r) { return r.kpis.iae_c_s; };
  const auto mo = [](const supervisor::RunResult& r) { return r.kpis.max_overshoot_c; };
  const auto sw = [](const supervisor::RunResult& r) { return static_cast<double>(r.switch_count); };

  SweepResult out;
  out.seeds = seeds;
  out.scenarios = scenarios;
  out.policies = policies;
  for (const auto& sc : scenarios) {
    std::string base = baseline;
    if (base.empty()) {
      double best = std::numeric_limits<double>::infinity();
      for (const auto& po : policies) {
        if (po.rfind("fixed:", 0) != 0) continue;
        const double m = SpreadOf(series(sc, po, iae)).median;
        if (m < best) {  // a NaN median is never best
          best = m;
          base = po;
        }
      }
      if (base.empty()) {  // no fixed policy, or every fixed median NaN
        const auto first_fixed = std::find_if(policies.begin(), policies.end(),
                                              [](const std::string& p) { return p.rfind("fixed:", 0) == 0; });
        base = first_fixed != policies.end() ? *first_fixed : policies.front();
      }
    }
    out.baselines.push_back(base);
    const auto base_iae = series(sc, base, iae);
    const auto base_mo = series(sc, base, mo);
    for (const auto& po : policies) {
      SweepRow row;
      row.scenario = sc;
      row.policy = po;
      const auto v_iae = series(sc, po, iae);
      const auto v_mo = series(sc, po, mo);
      row.iae_c_s = SpreadOf(v_iae);
      row.max_overshoot_c = SpreadOf(v_mo);
      row.switch_count = SpreadOf(series(sc, po, sw));
      row.is_baseline = po == base;
      if (!row.is_baseline) {
        row.iae_vs_baseline = PairedOf(v_iae, base_iae);
        row.overshoot_vs_baseline = PairedOf(v_mo, base_mo);
      }
      out.rows.push_back(row);
    }
  }
  out.runs = std::move(runs);
  return out;
}

std::vector<std::string> SweepTableHeader() {
  return {"policy",        "IAE median [C s]", "IAE mean ± sd",        "MO median [C]", "MO mean ± sd",
          "switches median", "dIAE mean ± sd", "IAE lower/tie/higher", "p",             "dMO mean ± sd",
          "MO lower/tie/higher", "p"};
}

std::vector<std::string> SweepTableCells(const SweepRow& r) {
  std::vector<std::string> c{r.policy,
                             Fixed(r.iae_c_s.median, 1),
                             MeanSd(r.iae_c_s.mean, r.iae_c_s.sd, 1),
                             Fixed(r.max_overshoot_c.median, 4),
                             MeanSd(r.max_overshoot_c.mean, r.max_overshoot_c.sd, 4),
                             Fixed(r.switch_count.median, 1)};
  if (r.is_baseline) {
    c.push_back("baseline");
    c.resize(SweepTableHeader().size());
    return c;
  }
  for (const auto& [paired, digits] : {std::pair<const Paired*, int>{&r.iae_vs_baseline, 1},
                                       std::pair<const Paired*, int>{&r.overshoot_vs_baseline, 4}}) {
    c.push_back(SignedMeanSd(paired->mean_diff, paired->sd_diff, digits));
    c.push_back(std::to_string(paired->lower) + "/" + std::to_string(paired->ties) + "/" +
                std::to_string(paired->higher));
    c.push_back(PValue(paired->sign_test_p));
  }
  return c;
}

std::string SweepTable(const SweepResult& sw) {
  std::ostringstream os;
  const std::vector<std::string> header = SweepTableHeader();
  for (size_t s = 0; s < sw.scenarios.size(); ++s) {
    os << "### " << sw.scenarios[s] << ": seeds " << FormatSeedList(sw.seeds) << " (n = " << sw.seeds.size()
       << "), paired against " << sw.baselines[s] << "\n\n|";
    for (const auto& h : header) os << ' ' << h << " |";
    os << "\n|---|";
    for (size_t i = 1; i < header.size(); ++i) os << "---:|";
    os << "\n";
    for (const auto& r : sw.rows) {
      if (r.scenario != sw.scenarios[s]) continue;
      os << '|';
      for (const auto& cell : SweepTableCells(r)) os << (cell.empty() ? " |" : " " + cell + " |");
      os << "\n";
    }
    for (const auto& r : sw.rows) {
      if (r.scenario != sw.scenarios[s]) continue;
      for (const auto& [what, spread] : {std::pair<const char*, const Spread*>{"IAE", &r.iae_c_s},
                                         std::pair<const char*, const Spread*>{"MO", &r.max_overshoot_c}})
        if (spread->nonfinite > 0)
          os << "- " << r.policy << ": " << spread->nonfinite << " non-finite " << what
             << " value(s) left out of its statistics\n";
    }
    os << "\n";
  }
  os << "d = policy minus baseline on the same seed (negative is better); lower/tie/higher counts the seeds; "
        "p: two-sided exact sign test, ties dropped.\n";
  return os.str();
}

SweepResult SeedSweep(const std::vector<scenarios::Scenario>& scs, const SweepOptions& opt) {
  if (opt.compare.out_dir.empty()) throw std::invalid_argument("compare: an output folder is required");
  if (opt.seeds.empty()) throw std::invalid_argument("--seeds: empty list");
  if (opt.seeds.size() > kMaxSweepSeeds)
    throw std::invalid_argument("--seeds: more than " + std::to_string(kMaxSweepSeeds) + " seeds");
  {
    std::set<std::uint64_t> seen;
    for (const auto seed : opt.seeds) {
      if (seed >= scenarios::kSeedLimit) throw std::invalid_argument("--seeds: seed " + std::to_string(seed) + " is not below 2^63");
      if (!seen.insert(seed).second)
        throw std::invalid_argument("--seeds: seed " + std::to_string(seed) + " is listed twice");
    }
  }
  const std::vector<CompareRow> grid_rows = CheckedRows(scs, opt.compare);
  std::vector<std::string> policies;  // the rows' names: policies, or policy@variant
  for (const auto& row : grid_rows) policies.push_back(row.name);
  CheckBaseline(opt.baseline, policies);

  namespace fs = std::filesystem;
  const fs::path out(opt.compare.out_dir);
  fs::create_directories(out);
  // No summary from an earlier sweep or comparison in OUT may look like this sweep's result.
  RemoveSummaries(out);
  for (const auto& e : fs::directory_iterator(out))
    if (e.is_directory() && e.path().filename().string().rfind("seed_", 0) == 0)
      for (const char* f : kCompareSummaryFiles) fs::remove(e.path() / f);
  auto seed_dir = [&](std::uint64_t seed) { return out / ("seed_" + std::to_string(seed)); };

  std::vector<GridRun> grid;
  for (const auto seed : opt.seeds)
    for (const auto& sc : scs)
      for (const auto& row : grid_rows) {
        GridRun g = GridRunOf(sc, row, seed_dir(seed) / sc.name / row.folder);
        g.scenario.seed = seed;
        grid.push_back(std::move(g));
      }
  std::vector<supervisor::RunResult> runs = RunGrid(grid, opt.compare);

  const size_t per_seed = scs.size() * policies.size();
  std::string csv = "seed," + SummaryCsvHeader() + "\n";
  for (size_t k = 0; k < opt.seeds.size(); ++k) {
    const std::vector<supervisor::RunResult> of_seed(runs.begin() + static_cast<std::ptrdiff_t>(k * per_seed),
                                         runs.begin() + static_cast<std::ptrdiff_t>((k + 1) * per_seed));
    WriteCompareSummary(seed_dir(opt.seeds[k]), of_seed);
    for (const auto& r : of_seed) csv += std::to_string(r.seed) + "," + SummaryCsvRow(r) + "\n";
  }

  std::vector<std::string> names;
  for (const auto& sc : scs) names.push_back(sc.name);
  SweepResult result = SweepStatistics(std::move(runs), opt.seeds, names, policies, opt.baseline);
  result.plant = opt.compare.plant;
  result.accommodate = opt.compare.accommodate;

  nlohmann::ordered_json j;
  j["seeds"] = result.seeds;
  j["seed_list"] = FormatSeedList(result.seeds);
  j["plant"] = opt.compare.plant;
  j["accommodate"] = opt.compare.accommodate;
  j["policies"] = result.policies;
  j["baseline_option"] = opt.baseline;  // "" : chosen per scenario from the runs (ReadSweep re-derives it)
  nlohmann::ordered_json per_scenario = nlohmann::ordered_json::array();
  for (size_t s = 0; s < result.scenarios.size(); ++s) {
    nlohmann::ordered_json sj;
    sj["scenario"] = result.scenarios[s];
    sj["baseline"] = result.baselines[s];
    nlohmann::ordered_json rows = nlohmann::ordered_json::array();
    for (const auto& r : result.rows) {
      if (r.scenario != result.scenarios[s]) continue;
      nlohmann::ordered_json rj;
      rj["policy"] = r.policy;
      rj["baseline"] = r.is_baseline;
      rj["iae_c_s"] = SpreadJson(r.iae_c_s);
      rj["max_overshoot_c"] = SpreadJson(r.max_overshoot_c);
      rj["switch_count"] = SpreadJson(r.switch_count);
      rj["iae_vs_baseline"] = r.is_baseline ? nlohmann::ordered_json() : PairedJson(r.iae_vs_baseline);
      rj["max_overshoot_vs_baseline"] = r.is_baseline ? nlohmann::ordered_json() : PairedJson(r.overshoot_vs_baseline);
      rows.push_back(rj);
    }
    sj["policies"] = rows;
    per_scenario.push_back(sj);
  }
  j["scenarios"] = per_scenario;
  supervisor::WriteFileAtomically(out / "sweep.csv", csv);
  supervisor::WriteFileAtomically(out / "sweep.md", SweepTable(result));
  supervisor::WriteFileAtomically(out / "sweep.json", formats::DumpJson(j, 2) + "\n");  // last: the completion marker
  return result;
}

namespace {

namespace fs = std::filesystem;

/// "sweep: FILE: key 'KEY' EXPECTED", the error of a bad sweep.json key.
std::runtime_error BadKey(const fs::path& jpath, const std::string& key, const std::string& expected) {
  return std::runtime_error("sweep: " + jpath.string() + ": key '" + key + "' " + expected);
}

/// What sweep.json lists: the seeds, policies, scenarios and their recorded
/// baselines; `json` for the keys read after the runs.
struct SweepListing {
  nlohmann::ordered_json json;
  std::vector<std::uint64_t> seeds;
  std::vector<std::string> policies, scenarios, baselines;
};

/// A sweep's folder holds both files; refused before reading either.
void RequireSweepFiles(const fs::path& jpath, const fs::path& cpath) {
  for (const fs::path& p : {jpath, cpath})
    if (!fs::is_regular_file(p))
      throw std::runtime_error("sweep: " + p.string() + " is missing (a seed sweep's folder holds sweep.json and "
                               "sweep.csv: hrsg compare ... --seeds LIST)");
}

/// sweep.json's lists, each checked for its type (the seeds' distinctness
/// is checked with the baseline, after sweep.csv).
SweepListing ReadSweepListing(const fs::path& jpath) {
  SweepListing l;
  l.json = report_detail::ReadJson(jpath);
  const nlohmann::ordered_json& j = l.json;
  auto strings = [&](const nlohmann::ordered_json& a, const std::string& key) {
    if (!a.is_array() || a.empty()) throw BadKey(jpath, key, "is not a non-empty list");
    std::vector<std::string> v;
    for (const auto& e : a) {
      if (!e.is_string()) throw BadKey(jpath, key, "holds a value that is not a string");
      v.push_back(e.get<std::string>());
    }
    return v;
  };
  if (!j.is_object()) throw std::runtime_error("sweep: " + jpath.string() + " is not an object");
  if (!j.contains("seeds") || !j["seeds"].is_array() || j["seeds"].empty())
    throw BadKey(jpath, "seeds", "is not a non-empty list");
  for (const auto& e : j["seeds"]) {
    if (!e.is_number_unsigned()) throw BadKey(jpath, "seeds", "holds a value that is not a seed");
    l.seeds.push_back(e.get<std::uint64_t>());
  }
  l.policies = strings(j.value("policies", nlohmann::ordered_json()), "policies");
  if (!j.contains("scenarios") || !j["scenarios"].is_array() || j["scenarios"].empty())
    throw BadKey(jpath, "scenarios", "is not a non-empty list");
  for (const auto& e : j["scenarios"]) {
    if (!e.is_object() || !e.contains("scenario") || !e["scenario"].is_string() || !e.contains("baseline") ||
        !e["baseline"].is_string())
      throw BadKey(jpath, "scenarios", "holds an entry without a 'scenario' and a 'baseline' string");
    l.scenarios.push_back(e["scenario"].get<std::string>());
    l.baselines.push_back(e["baseline"].get<std::string>());
  }
  return l;
}

/// One cell of sweep.csv into its field of `r` (columns it does not know
/// are ignored); `where` names the file and line in errors.
void SetRunCell(const std::string& col, const std::string& v, const std::string& where, supervisor::RunResult& r) {
  auto number = [&]() {
    if (v == "NaN") return std::numeric_limits<double>::quiet_NaN();
    if (v == "Infinity") return std::numeric_limits<double>::infinity();
    if (v == "-Infinity") return -std::numeric_limits<double>::infinity();
    double x = 0.0;
    const auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
    if (v.empty() || ec != std::errc() || ptr != v.data() + v.size())
      throw std::runtime_error("sweep: " + where + ", column " + col + ": '" + v + "' is not a number");
    return x;
  };
  if (col == "seed") {
    const auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), r.seed);
    if (v.empty() || ec != std::errc() || ptr != v.data() + v.size())
      throw std::runtime_error("sweep: " + where + ", column seed: '" + v + "' is not a seed");
  } else if (col == "scenario") {
    r.scenario = v;
  } else if (col == "policy") {
    r.policy = v;
  } else if (col == "plant") {
    r.plant = v;
  } else if (col == "iae_c_s") {
    r.kpis.iae_c_s = number();
  } else if (col == "max_overshoot_c") {
    r.kpis.max_overshoot_c = number();
  } else if (col == "settling_time_s") {
    if (!v.empty()) r.kpis.settling_time_s = number();  // empty: never settled
  } else if (col == "control_effort_variance") {
    r.kpis.control_effort_variance = number();
  } else if (col == "max_undershoot_c") {
    r.kpis.max_undershoot_c = number();
  } else if (col == "time_outside_5c_s") {
    r.kpis.time_outside_5c_s = number();
  } else if (col == "switch_count") {
    const auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), r.switch_count);
    if (v.empty() || ec != std::errc() || ptr != v.data() + v.size() || r.switch_count < 0)
      throw std::runtime_error("sweep: " + where + ", column switch_count: '" + v + "' is not a count");
  }
}

/// sweep.csv: one run per row, with what the file holds of it. The header
/// must name the columns the statistics use.
std::vector<supervisor::RunResult> ReadSweepRuns(const fs::path& cpath) {
  std::vector<supervisor::RunResult> runs;
  std::vector<std::string> header;
  size_t line = 0;
  report_detail::ParseCsv(report_detail::ReadText(cpath), [&](const std::vector<std::string>& cells) {
    ++line;
    if (header.empty()) {
      header = cells;
      for (const char* need : {"seed", "scenario", "policy", "iae_c_s", "max_overshoot_c", "switch_count"})
        if (std::find(header.begin(), header.end(), need) == header.end())
          throw std::runtime_error("sweep: " + cpath.string() + " line 1: no column '" + need + "'");
      return;
    }
    const std::string where = cpath.string() + " line " + std::to_string(line);
    if (cells.size() != header.size())
      throw std::runtime_error("sweep: " + where + " has " + std::to_string(cells.size()) + " cells (header has " +
                               std::to_string(header.size()) + ")");
    supervisor::RunResult r;
    for (size_t c = 0; c < cells.size(); ++c) SetRunCell(header[c], cells[c], where, r);
    runs.push_back(std::move(r));
  });
  if (header.empty()) throw std::runtime_error("sweep: " + cpath.string() + " is empty (expected a header row)");
  return runs;
}

/// The baseline as it was asked for: named (every scenario pairs against
/// it), or chosen per scenario from the runs, which must then give the
/// recorded ones again. A sweep.json without the key (older) is read by
/// what it records. Also refuses a seed listed twice.
std::string CheckedBaselineOption(const SweepListing& l, const fs::path& jpath) {
  const nlohmann::ordered_json& j = l.json;
  std::string baseline_option;
  if (j.contains("baseline_option")) {
    if (!j["baseline_option"].is_string()) throw BadKey(jpath, "baseline_option", "is not a string");
    baseline_option = j["baseline_option"].get<std::string>();
  } else if (std::all_of(l.baselines.begin(), l.baselines.end(),
                         [&](const std::string& b) { return b == l.baselines.front(); })) {
    baseline_option = l.baselines.front();
  }
  {
    std::set<std::uint64_t> seen;
    for (const auto seed : l.seeds)
      if (!seen.insert(seed).second) throw BadKey(jpath, "seeds", "lists seed " + std::to_string(seed) + " twice");
  }
  if (!baseline_option.empty() && std::find(l.policies.begin(), l.policies.end(), baseline_option) == l.policies.end())
    throw BadKey(jpath, j.contains("baseline_option") ? "baseline_option" : "scenarios",
                 "names baseline '" + baseline_option + "', which is not one of its policies");
  return baseline_option;
}

/// The statistics recomputed from the runs (SweepStatistics), which must be
/// exactly the runs sweep.json lists and give its recorded baselines.
SweepResult RecomputeSweep(std::vector<supervisor::RunResult> runs, const SweepListing& l,
                           const std::string& baseline_option, const fs::path& jpath, const fs::path& cpath) {
  SweepResult out;
  try {
    out = SweepStatistics(std::move(runs), l.seeds, l.scenarios, l.policies, baseline_option);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(std::string(e.what()) + " (" + jpath.string() + " against " + cpath.string() + ")");
  }
  const size_t listed = l.seeds.size() * l.scenarios.size() * l.policies.size();
  if (out.runs.size() != listed)
    throw std::runtime_error("sweep: " + cpath.string() + " has " + std::to_string(out.runs.size()) + " runs; " +
                             jpath.string() + " lists " + std::to_string(listed));
  for (size_t s = 0; s < l.scenarios.size(); ++s)
    if (out.baselines[s] != l.baselines[s])
      throw std::runtime_error("sweep: " + jpath.string() + " records baseline " + l.baselines[s] + " for " +
                               l.scenarios[s] + "; the runs of " + cpath.string() + " give " + out.baselines[s]);
  return out;
}

/// The runs' plant and accommodation, as sweep.json records them (an older
/// one without the keys keeps SweepResult's defaults).
void ReadRunSettings(const nlohmann::ordered_json& j, const fs::path& jpath, SweepResult& out) {
  if (j.contains("plant")) {
    if (!j["plant"].is_string()) throw BadKey(jpath, "plant", "is not a string");
    out.plant = j["plant"].get<std::string>();
  }
  if (j.contains("accommodate")) {
    if (!j["accommodate"].is_boolean()) throw BadKey(jpath, "accommodate", "is not true or false");
    out.accommodate = j["accommodate"].get<bool>();
  }
}

}  // namespace

SweepResult ReadSweep(const std::filesystem::path& dir) {
  const fs::path jpath = dir / "sweep.json", cpath = dir / "sweep.csv";
  RequireSweepFiles(jpath, cpath);
  const SweepListing listing = ReadSweepListing(jpath);
  std::vector<supervisor::RunResult> runs = ReadSweepRuns(cpath);
  const std::string baseline_option = CheckedBaselineOption(listing, jpath);
  SweepResult out = RecomputeSweep(std::move(runs), listing, baseline_option, jpath, cpath);
  ReadRunSettings(listing.json, jpath, out);
  return out;
}

}  // namespace hrsg::studies
