// r4.hpp: header-only C++17 wrapper over the r4 C ABI (r4.h).
//
//   r4::Model model = r4::Model::from_file("reward.r4");   // throws r4::Error
//   float r = model.reward(obs, act);                        // obs/act: any contiguous float range
//   auto res = model.try_reward(obs, act);                   // non-throwing: res.ok(), res.value, res.status
//
// Without any heap use (r4_model_init), in memory the caller owns:
//   static std::byte storage[64 * 1024];
//   r4::Model m = r4::Model::in_place(bytes, len, storage);  // or a std::span<std::byte> in C++20
//
// RAII: the model is freed when the Model goes out of scope. Reward calls are
// real-time safe (no allocation, lock or system call) and may run
// concurrently on one Model from several threads.
#ifndef R4_HPP
#define R4_HPP

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "r4.h"

namespace r4 {

/// A failed r4 call: carries the status and its message.
class Error : public std::runtime_error {
 public:
  explicit Error(r4_status status)
      : std::runtime_error(std::string("r4: ") + r4_status_message(static_cast<int>(status))), status_(status) {}
  r4_status status() const noexcept { return status_; }

 private:
  r4_status status_;
};

/// A value or a status, for code that must not throw.
template <typename T>
struct Result {
  T value{};
  r4_status status = R4_OK;
  bool ok() const noexcept { return status == R4_OK; }
  explicit operator bool() const noexcept { return ok(); }
  const char* message() const noexcept { return r4_status_message(static_cast<int>(status)); }
};

/// A model's hidden-layer widths (first layer first; empty for a linear
/// reward) and activations.
struct Layers {
  std::vector<std::size_t> widths;
  r4_activation activation = R4_ACTIVATION_RELU;
  r4_output_activation output_activation = R4_OUTPUT_LINEAR;
};

/// A pointer and a length: build from any contiguous range of floats.
struct FloatSpan {
  const float* data = nullptr;
  std::size_t size = 0;
  FloatSpan() = default;
  FloatSpan(const float* d, std::size_t n) noexcept : data(d), size(n) {}
  template <typename C, typename = decltype(std::declval<const C&>().data())>
  FloatSpan(const C& c) noexcept : data(c.data()), size(c.size()) {}  // NOLINT: implicit by design
  template <std::size_t N>
  FloatSpan(const float (&a)[N]) noexcept : data(a), size(N) {}  // NOLINT
};

/// Writable caller memory: build from any contiguous range of bytes
/// (std::vector<std::byte>, std::array<unsigned char, N>, std::span<std::byte> in C++20, a C array).
struct ByteSpan {
  void* data = nullptr;
  std::size_t size = 0;
  ByteSpan() = default;
  ByteSpan(void* d, std::size_t n) noexcept : data(d), size(n) {}
  template <typename C, typename = decltype(std::declval<C&>().data()),
            typename = std::enable_if_t<sizeof(*std::declval<C&>().data()) == 1>>
  ByteSpan(C& c) noexcept : data(static_cast<void*>(c.data())), size(c.size()) {}  // NOLINT: implicit by design
  template <typename B, std::size_t N, typename = std::enable_if_t<sizeof(B) == 1>>
  ByteSpan(B (&a)[N]) noexcept : data(static_cast<void*>(a)), size(N) {}  // NOLINT
};

inline void check(r4_status s) {
  if (s != R4_OK) throw Error(s);
}

/// An owned reward model.
class Model {
 public:
  /// Loads a model file; throws Error.
  static Model from_file(const std::string& path) {
    r4_model* m = nullptr;
    check(r4_model_from_file(path.c_str(), &m));
    return Model(m);
  }
  /// Decodes model bytes (copied); throws Error.
  static Model from_bytes(const std::uint8_t* bytes, std::size_t len) {
    r4_model* m = nullptr;
    check(r4_model_from_bytes(bytes, len, &m));
    return Model(m);
  }
  static Model from_bytes(const std::vector<std::uint8_t>& bytes) { return from_bytes(bytes.data(), bytes.size()); }
  /// Non-throwing loader.
  static Result<Model> try_from_file(const std::string& path) noexcept {
    r4_model* m = nullptr;
    Result<Model> r;
    r.status = r4_model_from_file(path.c_str(), &m);
    if (r.ok()) r.value = Model(m);
    return r;
  }

  /// Bytes of caller memory `in_place` needs for the model in `bytes` (validates it). Throws Error.
  static std::size_t required_size(const std::uint8_t* bytes, std::size_t len) {
    std::size_t n = 0;
    check(r4_model_required_size(bytes, len, &n));
    return n;
  }
  /// Builds the model inside `storage` with no heap allocation (r4_model_init): `storage` must
  /// outlive the Model and not be used otherwise meanwhile; `bytes` may be released afterwards.
  /// Too little storage throws Error(R4_BUFFER_TOO_SMALL): ask `required_size`.
  static Model in_place(const std::uint8_t* bytes, std::size_t len, ByteSpan storage) {
    r4_model* m = nullptr;
    check(r4_model_init(bytes, len, storage.data, storage.size, &m));
    return Model(m);
  }
  static Model in_place(const std::vector<std::uint8_t>& bytes, ByteSpan storage) {
    return in_place(bytes.data(), bytes.size(), storage);
  }
  /// Non-throwing `in_place`.
  static Result<Model> try_in_place(const std::uint8_t* bytes, std::size_t len, ByteSpan storage) noexcept {
    r4_model* m = nullptr;
    Result<Model> r;
    r.status = r4_model_init(bytes, len, storage.data, storage.size, &m);
    if (r.ok()) r.value = Model(m);
    return r;
  }

  Model() noexcept = default;
  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;
  Model(Model&& o) noexcept : m_(std::exchange(o.m_, nullptr)) {}
  Model& operator=(Model&& o) noexcept {
    if (this != &o) {
      r4_model_free(m_);
      m_ = std::exchange(o.m_, nullptr);
    }
    return *this;
  }
  ~Model() { r4_model_free(m_); }

  /// The underlying C handle (still owned by this Model).
  const r4_model* get() const noexcept { return m_; }
  explicit operator bool() const noexcept { return m_ != nullptr; }

  r4_model_info info() const {
    r4_model_info i{};
    check(r4_model_get_info(m_, &i));
    return i;
  }

  /// Hidden-layer widths and activations. Allocates: call it at start-up,
  /// not in the control loop. Throws Error.
  Layers layers() const {
    Layers l;
    l.widths.resize(info().hidden_layers);
    check(r4_model_get_layers(m_, l.widths.data(), l.widths.size(), &l.activation,
                              &l.output_activation));
    return l;
  }

  /// Reward for one (obs, act); act may be empty for a state-only model. Throws Error.
  float reward(FloatSpan obs, FloatSpan act = {}) const {
    float r = 0.0f;
    check(r4_reward(m_, obs.data, obs.size, act.data, act.size, &r));
    return r;
  }
  /// Non-throwing reward.
  Result<float> try_reward(FloatSpan obs, FloatSpan act = {}) const noexcept {
    Result<float> r;
    r.status = r4_reward(m_, obs.data, obs.size, act.data, act.size, &r.value);
    return r;
  }
  /// Ensemble mean and standard deviation. Throws Error.
  std::pair<float, float> reward_ensemble(FloatSpan obs, FloatSpan act = {}) const {
    float mean = 0.0f, sd = 0.0f;
    check(r4_reward_ensemble(m_, obs.data, obs.size, act.data, act.size, &mean, &sd));
    return {mean, sd};
  }
  /// Rewards of `rows` rows of row-major obs [rows, obs_dim] and act [rows, act_dim] into out [rows].
  void reward_batch(const float* obs, const float* act, std::size_t rows, float* out) const {
    check(r4_reward_batch(m_, obs, act, rows, out));
  }
  /// Batch over vectors sized rows * obs_dim and rows * act_dim. Throws Error.
  std::vector<float> reward_batch(const std::vector<float>& obs, const std::vector<float>& act) const {
    const r4_model_info i = info();
    if (i.obs_dim == 0 || obs.size() % i.obs_dim != 0) throw Error(R4_LENGTH_MISMATCH);
    const std::size_t rows = obs.size() / i.obs_dim;
    if (act.size() != rows * i.act_dim) throw Error(R4_LENGTH_MISMATCH);
    std::vector<float> out(rows);
    reward_batch(obs.data(), act.empty() ? nullptr : act.data(), rows, out.data());
    return out;
  }
  /// Predicted return of a trajectory of `steps` steps. Throws Error.
  double trajectory_return(const float* obs, const float* act, std::size_t steps) const {
    double g = 0.0;
    check(r4_return(m_, obs, act, steps, &g));
    return g;
  }

 private:
  explicit Model(r4_model* m) noexcept : m_(m) {}
  r4_model* m_ = nullptr;
};

/// The library version.
inline const char* version() noexcept { return r4_version(); }

}  // namespace r4

#endif  // R4_HPP
