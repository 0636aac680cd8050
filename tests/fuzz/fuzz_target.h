#pragma once
// Shared by the fuzz targets of tests/fuzz: the libFuzzer entry point and a
// check that aborts (so the fuzzer and the corpus driver report it) when a
// documented property does not hold.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

#define HRSG_FUZZ_CHECK(cond, what)                                                   \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      std::fprintf(stderr, "fuzz check failed: %s (%s:%d): %s\n", #cond, __FILE__, __LINE__, what); \
      std::abort();                                                                  \
    }                                                                                \
  } while (0)
