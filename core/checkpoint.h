// Checkpoints: a versioned binary file with a checksum, holding named tensors (network
// parameters, normaliser statistics, optimiser state).
//
// Format (little-endian): "TSCKPT\0\0" magic (8 bytes), format version (u32), tensor count (u32),
// then per tensor: name length (u32), name bytes, dtype (u8: 1 f32, 2 f64, 3 i64), element count
// (u64), raw elements; finally a CRC-32 (IEEE 802.3) of every preceding byte (u32).
//
// Saving writes "<path>.tmp.<pid>", flushes and fsyncs it, then renames it over <path>, so a
// crash never leaves a half-written file under the real name. Loading reads and verifies the
// whole file (magic, version, checksum, structure), then checks that every requested tensor
// exists with the requested dtype and size, and only then copies anything: a truncated,
// corrupted or mismatched file returns an error naming the file and the problem and leaves
// every target untouched.
#ifndef TAILSAFE_CORE_CHECKPOINT_H_
#define TAILSAFE_CORE_CHECKPOINT_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace tailsafe::core {

inline constexpr std::uint32_t kCheckpointVersion = 1;

enum class DType : std::uint8_t { kF32 = 1, kF64 = 2, kI64 = 3 };

// A named view of contiguous memory owned by a component.
struct TensorRef {
  std::string name;
  DType dtype;
  void* data;
  std::uint64_t count;

  static TensorRef F32(std::string name, float* p, std::uint64_t n) {
    return {std::move(name), DType::kF32, p, n};
  }
  static TensorRef F64(std::string name, double* p, std::uint64_t n) {
    return {std::move(name), DType::kF64, p, n};
  }
  static TensorRef I64(std::string name, std::int64_t* p, std::uint64_t n) {
    return {std::move(name), DType::kI64, p, n};
  }
};

// Writes the tensors atomically (temporary file + rename).
Status SaveCheckpoint(const std::string& path, const std::vector<TensorRef>& tensors);

// Fills every tensor from the file, or changes nothing and returns why not.
Status LoadCheckpoint(const std::string& path, const std::vector<TensorRef>& tensors);

// Copies every tensor of `to` from the tensor of the same name in `from` (same type and size),
// as LoadCheckpoint would from a file `from` was saved to; changes nothing and names the tensor
// when one is missing or differs.
Status CopyTensors(const std::vector<TensorRef>& from, const std::vector<TensorRef>& to);

// The i64 tensor `name` of a file, whatever its length (the state snapshots of core/state.h).
Result<std::vector<std::int64_t>> LoadCheckpointWords(const std::string& path,
                                                      const std::string& name);

// Names of the tensors in a file (after full verification), in file order.
Result<std::vector<std::string>> ListCheckpoint(const std::string& path);

// CRC-32 (reflected polynomial 0xEDB88320), exposed for tests.
std::uint32_t Crc32(const unsigned char* data, std::size_t size);

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_CHECKPOINT_H_
