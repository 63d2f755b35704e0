#include "sltune/core/optimizer.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include "binary_io.h"
#include "sltune/core/range_check.h"

namespace sltune::core {
namespace {

// State layout, all little-endian:
//   magic "SLTOPTST" | u32 version | u32 kind | u32 scalar bytes |
//   u32 moment vector count | u64 num_params | i64 step |
//   vector count x num_params scalars (IEEE bits) | u64 FNV-1a 64 of all before.
constexpr char kMagic[8] = {'S', 'L', 'T', 'O', 'P', 'T', 'S', 'T'};
constexpr uint32_t kFormatVersion = 1;
constexpr std::size_t kHeaderBytes = 8 + 4 + 4 + 4 + 4 + 8 + 8;
constexpr std::size_t kChecksumBytes = 8;

using internal::Fnv1a64;

void AppendLittleEndian(std::string& out, uint64_t value, int num_bytes) {
  for (int i = 0; i < num_bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

uint64_t ReadLittleEndian(std::string_view bytes, std::size_t offset, int num_bytes) {
  uint64_t value = 0;
  for (int i = 0; i < num_bytes; ++i) {
    value |= static_cast<uint64_t>(static_cast<unsigned char>(bytes[offset + i])) << (8 * i);
  }
  return value;
}

template <typename T>
using BitsOf = std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>;

// Narrows to T, saturating at T's largest magnitude (out-of-range
// floating-point conversion is undefined behaviour, and an infinite moment
// would stop its parameter for good).
template <typename T>
T Saturate(double value) {
  constexpr double kLargest = static_cast<double>(std::numeric_limits<T>::max());
  if (value > kLargest) return std::numeric_limits<T>::max();
  if (value < -kLargest) return -std::numeric_limits<T>::max();
  return static_cast<T>(value);
}

int MomentVectorCount(OptimizerOptions::Kind kind) {
  return kind == OptimizerOptions::Kind::kAdam ? 2 : 1;
}

}  // namespace

const char* OptimizerKindName(OptimizerOptions::Kind kind) {
  switch (kind) {
    case OptimizerOptions::Kind::kRmsprop:
      return "rmsprop";
    case OptimizerOptions::Kind::kAdam:
      return "adam";
  }
  return "unknown";
}

Status OptimizerOptions::Check() const {
  if (kind != Kind::kRmsprop && kind != Kind::kAdam) {
    return InvalidArgument("optimizer kind must be rmsprop or adam, got " +
                           std::to_string(static_cast<int>(kind)));
  }
  // Each test is written so that NaN fails it.
  SLTUNE_RETURN_IF_ERROR(CheckInRange("optimizer learning_rate", learning_rate, kLearningRateRange));
  SLTUNE_RETURN_IF_ERROR(CheckInRange("optimizer decay_every", decay_every, kLearningRateDecayEveryRange));
  SLTUNE_RETURN_IF_ERROR(CheckInRange("optimizer decay_factor", decay_factor, kLearningRateDecayFactorRange));
  if (!(rmsprop_decay >= 0.0 && rmsprop_decay < 1.0)) {
    return InvalidArgument("optimizer rmsprop_decay must be in [0, 1), got " +
                           FormatNumber(rmsprop_decay));
  }
  SLTUNE_RETURN_IF_ERROR(CheckInRange("optimizer rmsprop_initial_mean_square", rmsprop_initial_mean_square,
                                      kRmspropInitialMeanSquareRange));
  if (!(beta1 >= 0.0 && beta1 < 1.0)) {
    return InvalidArgument("optimizer beta1 must be in [0, 1), got " + FormatNumber(beta1));
  }
  if (!(beta2 >= 0.0 && beta2 < 1.0)) {
    return InvalidArgument("optimizer beta2 must be in [0, 1), got " + FormatNumber(beta2));
  }
  if (!(epsilon > 0.0 && epsilon <= 1.0)) {
    return InvalidArgument("optimizer epsilon must be in (0, 1], got " + FormatNumber(epsilon));
  }
  return Status::Ok();
}

double OptimizerOptions::LearningRateAt(int64_t step) const {
  // Invalid options never reach Step; this only keeps the division defined.
  if (step < 0 || decay_every < 1) return learning_rate;
  const int64_t decays = step / decay_every;
  return learning_rate * std::pow(decay_factor, static_cast<double>(decays));
}

template <typename T>
OptimizerT<T>::OptimizerT(OptimizerOptions options, std::size_t num_params)
    : options_(options), num_params_(num_params) {
  if (options_.kind == OptimizerOptions::Kind::kAdam) {
    first_.assign(num_params_, T(0));
    second_.assign(num_params_, T(0));
  } else {
    first_.assign(num_params_, Saturate<T>(options_.rmsprop_initial_mean_square));
  }
}

template <typename T>
Status OptimizerT<T>::Step(std::span<T> params, std::span<const T> grads) {
  if (params.size() != num_params_ || grads.size() != num_params_) {
    return InvalidArgument("optimizer step: params has " + std::to_string(params.size()) +
                           " values and grads " + std::to_string(grads.size()) +
                           "; both must have num_params = " + std::to_string(num_params_));
  }
  SLTUNE_RETURN_IF_ERROR(options_.Check());
  for (std::size_t i = 0; i < num_params_; ++i) {
    if (!std::isfinite(grads[i])) {
      return InvalidArgument("optimizer step: grads[" + std::to_string(i) + "] is " +
                             FormatNumber(static_cast<double>(grads[i])) +
                             "; gradients must be finite");
    }
    if (!std::isfinite(params[i])) {
      return InvalidArgument("optimizer step: params[" + std::to_string(i) + "] is " +
                             FormatNumber(static_cast<double>(params[i])) +
                             "; parameters must be finite");
    }
  }

  // Arithmetic in double, moments stored in T: the stored value is what the
  // update uses, so a restored state continues exactly.
  const double rate = options_.LearningRateAt(step_);
  const double epsilon = options_.epsilon;
  if (options_.kind == OptimizerOptions::Kind::kRmsprop) {
    // TensorFlow 1 RMSProp (momentum 0): ms = d ms + (1 - d) g^2;
    // p -= lr g / sqrt(ms + eps).
    const double decay = options_.rmsprop_decay;
    const double keep = 1.0 - decay;
    for (std::size_t i = 0; i < num_params_; ++i) {
      const double g = static_cast<double>(grads[i]);
      first_[i] = Saturate<T>(decay * static_cast<double>(first_[i]) + keep * g * g);
      const double update = rate * g / std::sqrt(static_cast<double>(first_[i]) + epsilon);
      params[i] = Saturate<T>(static_cast<double>(params[i]) - update);
    }
  } else {
    // Adam (Kingma & Ba) with bias correction; eps outside the square root.
    const double beta1 = options_.beta1;
    const double beta2 = options_.beta2;
    const double t = static_cast<double>(step_ + 1);
    const double correction1 = 1.0 - std::pow(beta1, t);
    const double correction2 = 1.0 - std::pow(beta2, t);
    for (std::size_t i = 0; i < num_params_; ++i) {
      const double g = static_cast<double>(grads[i]);
      first_[i] = Saturate<T>(beta1 * static_cast<double>(first_[i]) + (1.0 - beta1) * g);
      second_[i] = Saturate<T>(beta2 * static_cast<double>(second_[i]) + (1.0 - beta2) * g * g);
      const double m_hat = static_cast<double>(first_[i]) / correction1;
      const double v_hat = static_cast<double>(second_[i]) / correction2;
      const double update = rate * m_hat / (std::sqrt(v_hat) + epsilon);
      params[i] = Saturate<T>(static_cast<double>(params[i]) - update);
    }
  }
  ++step_;
  return Status::Ok();
}

template <typename T>
std::string OptimizerT<T>::SerializeState() const {
  const int vector_count = MomentVectorCount(options_.kind);
  std::string out;
  out.reserve(kHeaderBytes + vector_count * num_params_ * sizeof(T) + kChecksumBytes);
  out.append(kMagic, sizeof(kMagic));
  AppendLittleEndian(out, kFormatVersion, 4);
  AppendLittleEndian(out, static_cast<uint32_t>(options_.kind), 4);
  AppendLittleEndian(out, sizeof(T), 4);
  AppendLittleEndian(out, static_cast<uint32_t>(vector_count), 4);
  AppendLittleEndian(out, num_params_, 8);
  AppendLittleEndian(out, static_cast<uint64_t>(step_), 8);
  for (const std::vector<T>* moments : {&first_, &second_}) {
    if (moments == &second_ && vector_count < 2) break;
    for (const T value : *moments) {
      AppendLittleEndian(out, std::bit_cast<BitsOf<T>>(value), sizeof(T));
    }
  }
  AppendLittleEndian(out, Fnv1a64(out), 8);
  return out;
}

template <typename T>
Status OptimizerT<T>::RestoreState(std::string_view bytes) {
  const std::string here = "optimizer state: ";
  if (bytes.size() < kHeaderBytes + kChecksumBytes) {
    return InvalidArgument(here + "only " + std::to_string(bytes.size()) +
                           " bytes; a state has at least " +
                           std::to_string(kHeaderBytes + kChecksumBytes));
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return InvalidArgument(here + "bad magic; this is not an sltune optimizer state");
  }
  const uint64_t version = ReadLittleEndian(bytes, 8, 4);
  if (version != kFormatVersion) {
    return InvalidArgument(here + "format version " + std::to_string(version) +
                           " is not supported (expected " + std::to_string(kFormatVersion) + ")");
  }
  const std::size_t body_bytes = bytes.size() - kChecksumBytes;
  if (Fnv1a64(bytes.substr(0, body_bytes)) != ReadLittleEndian(bytes, body_bytes, 8)) {
    return InvalidArgument(here + "corrupt (checksum mismatch)");
  }
  const uint64_t kind = ReadLittleEndian(bytes, 12, 4);
  const uint64_t scalar_bytes = ReadLittleEndian(bytes, 16, 4);
  const uint64_t vector_count = ReadLittleEndian(bytes, 20, 4);
  const uint64_t num_params = ReadLittleEndian(bytes, 24, 8);
  const int64_t step = static_cast<int64_t>(ReadLittleEndian(bytes, 32, 8));
  if (kind != static_cast<uint64_t>(options_.kind)) {
    const char* state_kind =
        kind <= 1 ? OptimizerKindName(static_cast<OptimizerOptions::Kind>(kind)) : "unknown";
    return InvalidArgument(here + "kind is " + state_kind + " (" + std::to_string(kind) +
                           "), but this optimizer is " + OptimizerKindName(options_.kind));
  }
  if (scalar_bytes != sizeof(T)) {
    return InvalidArgument(here + "holds " + std::to_string(scalar_bytes) +
                           "-byte values, but this optimizer uses " + std::to_string(sizeof(T)) +
                           "-byte values");
  }
  if (num_params != num_params_) {
    return InvalidArgument(here + "has " + std::to_string(num_params) +
                           " parameters, but this optimizer has " + std::to_string(num_params_));
  }
  const int expected_vectors = MomentVectorCount(options_.kind);
  if (vector_count != static_cast<uint64_t>(expected_vectors)) {
    return InvalidArgument(here + "has " + std::to_string(vector_count) + " moment vectors; " +
                           OptimizerKindName(options_.kind) + " keeps " +
                           std::to_string(expected_vectors));
  }
  if (step < 0) return InvalidArgument(here + "step must be >= 0, got " + std::to_string(step));
  const std::size_t expected_size =
      kHeaderBytes + expected_vectors * num_params_ * sizeof(T) + kChecksumBytes;
  if (bytes.size() != expected_size) {
    return InvalidArgument(here + std::to_string(bytes.size()) + " bytes, but its header needs " +
                           std::to_string(expected_size));
  }

  std::vector<T> first(num_params_);
  std::vector<T> second(expected_vectors == 2 ? num_params_ : 0);
  std::size_t offset = kHeaderBytes;
  for (std::vector<T>* moments : {&first, &second}) {
    for (T& value : *moments) {
      value = std::bit_cast<T>(static_cast<BitsOf<T>>(ReadLittleEndian(bytes, offset, sizeof(T))));
      offset += sizeof(T);
    }
  }
  // Adam's first moment may be negative; every mean square must be >= 0.
  const bool first_signed = options_.kind == OptimizerOptions::Kind::kAdam;
  for (std::size_t i = 0; i < num_params_; ++i) {
    const bool first_ok = std::isfinite(first[i]) && (first_signed || first[i] >= T(0));
    const bool second_ok = second.empty() || (std::isfinite(second[i]) && second[i] >= T(0));
    if (!first_ok || !second_ok) {
      return InvalidArgument(here + "moment " + std::to_string(i) +
                             " is out of range (moments must be finite, mean squares >= 0)");
    }
  }
  first_ = std::move(first);
  second_ = std::move(second);
  step_ = step;
  return Status::Ok();
}

template class OptimizerT<float>;
template class OptimizerT<double>;

}  // namespace sltune::core
