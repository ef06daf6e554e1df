// C++17 test of include/r4.hpp.
//
//   r4_test_cpp MODEL.r4 INPUTS.txt
//
// Prints the bits of Model::reward for each input row (as the C test does),
// and checks RAII, exceptions and the non-throwing variants.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <iostream>
#include <limits>
#include <vector>

#include "r4.hpp"

static int failures = 0;
#define CHECK(cond)                                                                  \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
      failures++;                                                                    \
    }                                                                                \
  } while (0)

static unsigned bits(float f) {
  unsigned u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

int main(int argc, char** argv) {
  if (argc != 3) return 2;
  r4::Model model = r4::Model::from_file(argv[1]);
  const r4_model_info info = model.info();
  const std::size_t d = info.obs_dim + info.act_dim;
  std::ifstream in(argv[2]);
  std::vector<float> obs, act;
  std::vector<float> row(d);
  std::size_t rows = 0;
  while (in >> row[0]) {
    for (std::size_t k = 1; k < d; k++) in >> row[k];
    obs.insert(obs.end(), row.begin(), row.begin() + static_cast<long>(info.obs_dim));
    act.insert(act.end(), row.begin() + static_cast<long>(info.obs_dim), row.end());
    rows++;
  }
  for (std::size_t i = 0; i < rows; i++) {
    const float r = model.reward(r4::FloatSpan(obs.data() + i * info.obs_dim, info.obs_dim),
                                 r4::FloatSpan(act.data() + i * info.act_dim, info.act_dim));
    auto [mean, sd] = model.reward_ensemble(r4::FloatSpan(obs.data() + i * info.obs_dim, info.obs_dim),
                                            r4::FloatSpan(act.data() + i * info.act_dim, info.act_dim));
    CHECK(bits(mean) == bits(r));
    // the caller compares the std's bits with the library's own
    std::printf("%08x std %08x\n", bits(r), bits(sd));
  }
  const std::vector<float> batch = model.reward_batch(obs, act);
  for (float b : batch) std::printf("batch %08x\n", bits(b));
  {
    const r4::Layers layers = model.layers();
    CHECK(layers.widths.size() == info.hidden_layers);
    std::printf("layers");
    for (std::size_t k = 0; k < layers.widths.size(); k++) {
      std::printf("%s%zu", k ? "," : " ", layers.widths[k]);
    }
    std::printf(" act %d out %d\n", static_cast<int>(layers.activation),
                static_cast<int>(layers.output_activation));
  }
  std::printf("return %.17g\n", model.trajectory_return(obs.data(), act.data(), rows));

  // Errors as exceptions, and the non-throwing variants.
  bool threw = false;
  try {
    (void)model.reward(r4::FloatSpan(obs.data(), info.obs_dim - 1), r4::FloatSpan(act.data(), info.act_dim));
  } catch (const r4::Error& e) {
    threw = e.status() == R4_LENGTH_MISMATCH && std::string(e.what()).find("length") != std::string::npos;
  }
  CHECK(threw);
  std::vector<float> bad(obs.begin(), obs.begin() + static_cast<long>(info.obs_dim));
  bad[0] = std::numeric_limits<float>::quiet_NaN();
  auto res = model.try_reward(bad, r4::FloatSpan(act.data(), info.act_dim));
  CHECK(!res.ok() && res.status == R4_NON_FINITE_INPUT);
  auto missing = r4::Model::try_from_file("/nonexistent/model.r4");
  CHECK(!missing.ok() && missing.status == R4_IO_ERROR);
  threw = false;
  try {
    r4::Model::from_file("/nonexistent/model.r4");
  } catch (const r4::Error& e) {
    threw = e.status() == R4_IO_ERROR;
  }
  CHECK(threw);
  // In caller memory, no heap: the same bits; too little memory is an error.
  {
    std::ifstream f(argv[1], std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    std::vector<std::byte> storage(r4::Model::required_size(bytes.data(), bytes.size()));
    const r4::Model placed = r4::Model::in_place(bytes, storage);
    for (std::size_t i = 0; i < rows; i++) {
      const r4::FloatSpan o(obs.data() + i * info.obs_dim, info.obs_dim);
      const r4::FloatSpan a(act.data() + i * info.act_dim, info.act_dim);
      CHECK(bits(placed.reward(o, a)) == bits(model.reward(o, a)));
    }
    unsigned char small[16];
    auto tight = r4::Model::try_in_place(bytes.data(), bytes.size(), small);
    CHECK(!tight.ok() && tight.status == R4_BUFFER_TOO_SMALL);
    threw = false;
    try {
      std::vector<std::byte> little(storage.size() - 1);
      (void)r4::Model::in_place(bytes, little);
    } catch (const r4::Error& e) {
      threw = e.status() == R4_BUFFER_TOO_SMALL;
    }
    CHECK(threw);
  }
  r4::Model moved = std::move(model);
  CHECK(!model && moved);
  CHECK(std::strlen(r4::version()) > 0);
  if (failures) std::fprintf(stderr, "%d check(s) failed\n", failures);
  return failures ? 1 : 0;
}
