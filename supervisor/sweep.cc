#include "supervisor/sweep.h"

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

#include "supervisor/json_rule.h"
#include "supervisor/run_log.h"

namespace hrsg::supervisor {

namespace {

std::uint64_t ParseSeed(std::string_view token, std::string_view item) {
  std::uint64_t v = 0;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, v);
  if (token.empty() || ec != std::errc() || ptr != end || v >= kSeedLimit)
    throw std::invalid_argument("--seeds: '" + std::string(item) + "' is not a seed or a range A-B of seeds " +
                                "(decimal integers in [0, 2^63))");
  return v;
}

std::string Trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t");
  return std::string(s.substr(b, e - b + 1));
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
  if (Trim(spec).empty()) throw std::invalid_argument("--seeds: empty list (expected e.g. 1-12 or 3,7,40-42)");
  std::string_view rest(spec);
  while (true) {
    const auto comma = rest.find(',');
    const std::string item = Trim(rest.substr(0, comma));
    if (item.empty()) throw std::invalid_argument("--seeds: empty item in '" + spec + "'");
    const auto dash = item.find('-', 1);  // not a leading sign: "-3" is caught as not a number
    std::uint64_t a = 0, b = 0;
    if (dash == std::string::npos) {
      a = b = ParseSeed(item, item);
    } else {
      a = ParseSeed(Trim(std::string_view(item).substr(0, dash)), item);
      b = ParseSeed(Trim(std::string_view(item).substr(dash + 1)), item);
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

SweepResult SweepStatistics(std::vector<RunResult> runs, const std::vector<std::uint64_t>& seeds,
                            const std::vector<std::string>& scenarios, const std::vector<std::string>& policies,
                            const std::string& baseline) {
  CheckBaseline(baseline, policies);
  std::map<std::tuple<std::string, std::string, std::uint64_t>, const RunResult*> index;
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
  const auto iae = [](const RunResult& r) { return r.kpis.iae_c_s; };
  const auto mo = [](const RunResult& r) { return r.kpis.max_overshoot_c; };
  const auto sw = [](const RunResult& r) { return static_cast<double>(r.switch_count); };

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

std::string SweepTable(const SweepResult& sw) {
  std::ostringstream os;
  for (size_t s = 0; s < sw.scenarios.size(); ++s) {
    os << "### " << sw.scenarios[s] << ": seeds " << FormatSeedList(sw.seeds) << " (n = " << sw.seeds.size()
       << "), paired against " << sw.baselines[s] << "\n\n";
    os << "| policy | IAE median [C s] | IAE mean ± sd | MO median [C] | MO mean ± sd | switches median "
          "| dIAE mean ± sd | IAE lower/tie/higher | p | dMO mean ± sd | MO lower/tie/higher | p |\n";
    os << "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& r : sw.rows) {
      if (r.scenario != sw.scenarios[s]) continue;
      os << "| " << r.policy << " | " << Fixed(r.iae_c_s.median, 1) << " | " << MeanSd(r.iae_c_s.mean, r.iae_c_s.sd, 1)
         << " | " << Fixed(r.max_overshoot_c.median, 4) << " | "
         << MeanSd(r.max_overshoot_c.mean, r.max_overshoot_c.sd, 4) << " | " << Fixed(r.switch_count.median, 1)
         << " | ";
      if (r.is_baseline) {
        os << "baseline | | | | | |\n";
        continue;
      }
      const Paired& a = r.iae_vs_baseline;
      const Paired& b = r.overshoot_vs_baseline;
      os << SignedMeanSd(a.mean_diff, a.sd_diff, 1) << " | " << a.lower << "/" << a.ties << "/" << a.higher << " | "
         << PValue(a.sign_test_p) << " | " << SignedMeanSd(b.mean_diff, b.sd_diff, 4) << " | " << b.lower << "/"
         << b.ties << "/" << b.higher << " | " << PValue(b.sign_test_p) << " |\n";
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
      if (seed >= kSeedLimit) throw std::invalid_argument("--seeds: seed " + std::to_string(seed) + " is not below 2^63");
      if (!seen.insert(seed).second)
        throw std::invalid_argument("--seeds: seed " + std::to_string(seed) + " is listed twice");
    }
  }
  const std::vector<std::string> policies = CheckedPolicies(scs, opt.compare);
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
      for (const auto& policy : policies) {
        GridRun g{sc, policy, (seed_dir(seed) / sc.name / PolicyFolder(policy)).string()};
        g.scenario.seed = seed;
        grid.push_back(std::move(g));
      }
  std::vector<RunResult> runs = RunGrid(grid, opt.compare);

  const size_t per_seed = scs.size() * policies.size();
  std::string csv = "seed," + SummaryCsvHeader() + "\n";
  for (size_t k = 0; k < opt.seeds.size(); ++k) {
    const std::vector<RunResult> of_seed(runs.begin() + static_cast<std::ptrdiff_t>(k * per_seed),
                                         runs.begin() + static_cast<std::ptrdiff_t>((k + 1) * per_seed));
    WriteCompareSummary(seed_dir(opt.seeds[k]), of_seed);
    for (const auto& r : of_seed) csv += std::to_string(r.seed) + "," + SummaryCsvRow(r) + "\n";
  }

  std::vector<std::string> names;
  for (const auto& sc : scs) names.push_back(sc.name);
  SweepResult result = SweepStatistics(std::move(runs), opt.seeds, names, policies, opt.baseline);

  nlohmann::ordered_json j;
  j["seeds"] = result.seeds;
  j["seed_list"] = FormatSeedList(result.seeds);
  j["plant"] = opt.compare.plant;
  j["accommodate"] = opt.compare.accommodate;
  j["policies"] = result.policies;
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
  StringifyNonFinite(j);  // T37
  WriteFileAtomically(out / "sweep.csv", csv);
  WriteFileAtomically(out / "sweep.md", SweepTable(result));
  WriteFileAtomically(out / "sweep.json", j.dump(2) + "\n");  // last: the completion marker
  return result;
}

}  // namespace hrsg::supervisor
