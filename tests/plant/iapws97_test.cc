#include "plant/iapws97.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/files.h"
#include "tests/support/fixtures.h"

namespace hrsg::plant {
namespace {

using Row = std::map<std::string, double>;

std::vector<Row> ReadFixture(const std::string& name) {
  const auto path = test_support::FixturesDir() / "iapws97" / name;
  const test_support::Csv csv = test_support::ReadCsv(path);
  EXPECT_FALSE(csv.header.empty()) << path;
  std::vector<Row> rows;
  for (const auto& cells : csv.rows) {
    Row row;
    for (size_t c = 0; c < csv.header.size(); ++c) row[csv.header[c]] = std::stod(cells.at(c));
    rows.push_back(row);
  }
  return rows;
}

double Rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

TEST(Iapws97, ForwardRegionsMatchFixtureTo1e8Relative) {
  const auto rows = ReadFixture("pt.csv");
  ASSERT_GT(rows.size(), 100u);
  int n1 = 0, n2 = 0;
  for (const auto& r : rows) {
    const double p = r.at("p_mpa"), t = r.at("t_k");
    const int region = static_cast<int>(r.at("region"));
    ASSERT_TRUE(region == 1 || region == 2);
    const If97Properties got = region == 1 ? If97Region1(p, t) : If97Region2(p, t);
    (region == 1 ? n1 : n2)++;
    SCOPED_TRACE("p=" + std::to_string(p) + " MPa, T=" + std::to_string(t) + " K, region " + std::to_string(region));
    EXPECT_LT(Rel(got.h_kj_kg, r.at("h_kj_kg")), 1e-8);
    EXPECT_LT(Rel(got.cp_kj_kgk, r.at("cp_kj_kgk")), 1e-8);
    EXPECT_LT(Rel(got.v_m3_kg, r.at("v_m3_kg")), 1e-8);
    EXPECT_LT(Rel(got.s_kj_kgk, r.at("s_kj_kgk")), 1e-8);
  }
  EXPECT_GT(n1, 10);
  EXPECT_GT(n2, 10);
}

TEST(Iapws97, StandardVerificationPointsRegion2) {
  // IF97 Table 15: T = 700 K, p = 30 MPa: h = 0.263149474e4 kJ/kg, v = 0.542946619e-2 m^3/kg.
  const If97Properties r = If97Region2(30.0, 700.0);
  EXPECT_NEAR(r.h_kj_kg, 0.263149474e4, 1e-5);
  EXPECT_NEAR(r.v_m3_kg, 0.542946619e-2, 1e-11);
}

TEST(Iapws97, EnthalpyOnlyPathAgreesWithFullProperties) {
  for (double p : {0.5, 4.0, 10.0, 16.0})
    for (double t : {650.0, 750.0, 900.0}) {
      double cp = 0.0;
      const double h = If97Region2Enthalpy(p, t, &cp);
      const If97Properties full = If97Region2(p, t);
      EXPECT_NEAR(h, full.h_kj_kg, 1e-12 * full.h_kj_kg);
      EXPECT_NEAR(cp, full.cp_kj_kgk, 1e-12 * full.cp_kj_kgk);
    }
}

TEST(Iapws97, B2bcLineIsSelfInverse) {
  // IF97 Table 24 check point: p = 0.1e3 MPa <-> h = 0.3516004323e4 kJ/kg.
  EXPECT_NEAR(If97B2bcPressure(0.3516004323e4), 100.0, 1e-6);
  EXPECT_NEAR(If97B2bcEnthalpy(100.0), 0.3516004323e4, 1e-6);
}

TEST(Iapws97, BackwardTemperatureMatchesFixtureTo1mK) {
  const auto rows = ReadFixture("ph.csv");
  ASSERT_GT(rows.size(), 50u);
  double worst_raw_k = 0.0;
  int in_2a = 0, in_2b = 0, in_2c = 0;
  for (const auto& r : rows) {
    const double p = r.at("p_mpa"), h = r.at("h_kj_kg"), t = r.at("t_k");
    if (p <= 4.0) ++in_2a;
    else if (p <= If97B2bcPressure(h)) ++in_2b;
    else ++in_2c;
    SCOPED_TRACE("p=" + std::to_string(p) + " MPa, h=" + std::to_string(h) + " kJ/kg");
    EXPECT_NEAR(If97Region2Temperature(p, h), t, 1e-3);
    worst_raw_k = std::max(worst_raw_k, std::abs(If97Region2TemperatureBackward(p, h) - t));
  }
  // The published backward equations are consistent with the forward ones to
  // within 10 mK (IF97 Table 3 permissible |dT| for 2a/2b/2c).
  EXPECT_LT(worst_raw_k, 10e-3);
  // The fixture's points all lie in 2b (the steam of this plant); 2a and 2c are
  // covered by the standard's verification points below.
  EXPECT_EQ(in_2b, static_cast<int>(rows.size()));
  RecordProperty("worst_raw_backward_error_k", std::to_string(worst_raw_k));
  std::cout << "raw backward worst |dT| = " << worst_raw_k << " K; subregions 2a/2b/2c: " << in_2a << "/" << in_2b
            << "/" << in_2c << "\n";
}

TEST(Iapws97, StandardBackwardVerificationPoints) {
  // IF97 Table 24 (T in K, raw backward equations).
  EXPECT_NEAR(If97Region2TemperatureBackward(0.001, 3000.0), 0.534433241e3, 1e-6);
  EXPECT_NEAR(If97Region2TemperatureBackward(3.0, 3000.0), 0.575373370e3, 1e-6);
  EXPECT_NEAR(If97Region2TemperatureBackward(3.0, 4000.0), 0.101077577e4, 1e-5);
  EXPECT_NEAR(If97Region2TemperatureBackward(5.0, 3500.0), 0.801299102e3, 1e-6);
  EXPECT_NEAR(If97Region2TemperatureBackward(5.0, 4000.0), 0.101531583e4, 1e-5);
  EXPECT_NEAR(If97Region2TemperatureBackward(25.0, 3500.0), 0.875279054e3, 1e-6);
  EXPECT_NEAR(If97Region2TemperatureBackward(40.0, 2700.0), 0.743056411e3, 1e-6);
  EXPECT_NEAR(If97Region2TemperatureBackward(60.0, 2700.0), 0.791137067e3, 1e-6);
  EXPECT_NEAR(If97Region2TemperatureBackward(60.0, 3200.0), 0.882756860e3, 1e-6);
}

TEST(Iapws97, RefinedTemperatureInvertsForwardEnthalpy) {
  for (double p : {1.0, 5.0, 10.0, 15.0})
    for (double t : {700.0, 780.0, 850.0}) {
      const double h = If97Region2Enthalpy(p, t);
      EXPECT_NEAR(If97Region2Temperature(p, h), t, 1e-9);
    }
}

}  // namespace
}  // namespace hrsg::plant
