#include "core/checkpoint.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>

namespace tailsafe::core {
namespace {

constexpr char kMagic[8] = {'T', 'S', 'C', 'K', 'P', 'T', '\0', '\0'};

std::size_t DTypeSize(DType t) {
  switch (t) {
    case DType::kF32:
      return 4;
    case DType::kF64:
      return 8;
    case DType::kI64:
      return 8;
  }
  return 0;
}

const char* DTypeName(DType t) {
  switch (t) {
    case DType::kF32:
      return "f32";
    case DType::kF64:
      return "f64";
    case DType::kI64:
      return "i64";
  }
  return "?";
}

template <typename T>
void Put(std::string& out, T value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

// Bounds-checked reader over the verified file bytes.
class Reader {
 public:
  Reader(const std::string& bytes, std::size_t end) : bytes_(bytes), end_(end) {}
  template <typename T>
  bool Get(T* value) {
    if (end_ - pos_ < sizeof(T)) return false;
    std::memcpy(value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool Skip(std::size_t n, std::size_t* start) {
    if (end_ - pos_ < n) return false;
    *start = pos_;
    pos_ += n;
    return true;
  }
  bool AtEnd() const { return pos_ == end_; }

 private:
  const std::string& bytes_;
  std::size_t end_;
  std::size_t pos_ = 0;
};

struct Entry {
  DType dtype;
  std::uint64_t count;
  std::size_t offset;  // of the first element in the file bytes
};

// Reads and fully verifies a file; fills the index of its tensors in file order.
Status ReadVerified(const std::string& path, std::string* bytes,
                    std::vector<std::pair<std::string, Entry>>* index) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFound("cannot open checkpoint '" + path + "'");
  bytes->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  if (in.bad()) return IoError("error reading checkpoint '" + path + "'");
  const std::string where = "checkpoint '" + path + "'";
  if (bytes->size() < sizeof(kMagic) + 12)
    return DataLoss(where + " is truncated (" + std::to_string(bytes->size()) + " bytes)");
  if (std::memcmp(bytes->data(), kMagic, sizeof(kMagic)) != 0)
    return DataLoss(where + " is not a tailsafe checkpoint (bad magic)");
  const std::size_t body = bytes->size() - 4;
  std::uint32_t stored_crc;
  std::memcpy(&stored_crc, bytes->data() + body, 4);
  const std::uint32_t crc = Crc32(reinterpret_cast<const unsigned char*>(bytes->data()), body);
  Reader r(*bytes, body);
  std::size_t ignored;
  r.Skip(sizeof(kMagic), &ignored);
  std::uint32_t version = 0, n = 0;
  r.Get(&version);
  if (crc != stored_crc) return DataLoss(where + " is corrupted or truncated (checksum mismatch)");
  if (version != kCheckpointVersion)
    return FailedPrecondition(where + " has format version " + std::to_string(version) +
                              ", this build reads version " + std::to_string(kCheckpointVersion));
  r.Get(&n);
  for (std::uint32_t i = 0; i < n; ++i) {
    std::uint32_t name_len;
    std::size_t name_at;
    std::uint8_t dtype;
    Entry e;
    if (!r.Get(&name_len) || !r.Skip(name_len, &name_at) || !r.Get(&dtype) ||
        (dtype < 1 || dtype > 3) || !r.Get(&e.count))
      return DataLoss(where + " has a malformed tensor header (#" + std::to_string(i) + ")");
    e.dtype = static_cast<DType>(dtype);
    if (e.count > body / DTypeSize(e.dtype) || !r.Skip(e.count * DTypeSize(e.dtype), &e.offset))
      return DataLoss(where + " has a tensor that runs past the end of the file");
    index->emplace_back(bytes->substr(name_at, name_len), e);
  }
  if (!r.AtEnd()) return DataLoss(where + " has trailing bytes after its tensors");
  return Status::Ok();
}

}  // namespace

std::uint32_t Crc32(const unsigned char* data, std::size_t size) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t crc = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < size; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFu;
}

Status SaveCheckpoint(const std::string& path, const std::vector<TensorRef>& tensors) {
  std::string out(kMagic, sizeof(kMagic));
  Put<std::uint32_t>(out, kCheckpointVersion);
  Put<std::uint32_t>(out, static_cast<std::uint32_t>(tensors.size()));
  std::map<std::string, int> seen;
  for (const TensorRef& t : tensors) {
    if (seen[t.name]++ > 0) return InvalidArgument("duplicate checkpoint tensor '" + t.name + "'");
    Put<std::uint32_t>(out, static_cast<std::uint32_t>(t.name.size()));
    out += t.name;
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(t.dtype));
    Put<std::uint64_t>(out, t.count);
    out.append(static_cast<const char*>(t.data), t.count * DTypeSize(t.dtype));
  }
  Put<std::uint32_t>(out, Crc32(reinterpret_cast<const unsigned char*>(out.data()), out.size()));

  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) return IoError("cannot create '" + tmp + "': " + std::strerror(errno));
  std::size_t done = 0;
  while (done < out.size()) {
    const ssize_t w = ::write(fd, out.data() + done, out.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      const std::string err = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      return IoError("cannot write '" + tmp + "': " + err);
    }
    done += static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    return IoError("cannot flush '" + tmp + "'");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string err = std::strerror(errno);
    ::unlink(tmp.c_str());
    return IoError("cannot rename '" + tmp + "' to '" + path + "': " + err);
  }
  return Status::Ok();
}

Status CopyTensors(const std::vector<TensorRef>& from, const std::vector<TensorRef>& to) {
  std::vector<const TensorRef*> source;
  for (const TensorRef& t : to) {
    const TensorRef* match = nullptr;
    for (const TensorRef& f : from)
      if (f.name == t.name) match = &f;
    if (match == nullptr) return InvalidArgument("tensor '" + t.name + "' is missing");
    if (match->dtype != t.dtype || match->count != t.count)
      return InvalidArgument("tensor '" + t.name + "' has another type or size");
    source.push_back(match);
  }
  for (std::size_t i = 0; i < to.size(); ++i) {
    const std::size_t bytes = to[i].dtype == DType::kF32 ? 4 : 8;
    std::memcpy(to[i].data, source[i]->data, bytes * to[i].count);
  }
  return Status::Ok();
}

Status LoadCheckpoint(const std::string& path, const std::vector<TensorRef>& tensors) {
  std::string bytes;
  std::vector<std::pair<std::string, Entry>> index;
  if (Status s = ReadVerified(path, &bytes, &index); !s.ok()) return s;
  std::map<std::string, Entry> by_name(index.begin(), index.end());
  const std::string where = "checkpoint '" + path + "'";
  // Verify everything before copying anything.
  for (const TensorRef& t : tensors) {
    auto it = by_name.find(t.name);
    if (it == by_name.end()) return FailedPrecondition(where + " has no tensor '" + t.name + "'");
    const Entry& e = it->second;
    if (e.dtype != t.dtype || e.count != t.count)
      return FailedPrecondition(where + ": tensor '" + t.name + "' is " + DTypeName(e.dtype) + "[" +
                                std::to_string(e.count) + "], expected " + DTypeName(t.dtype) +
                                "[" + std::to_string(t.count) +
                                "] (saved with another architecture?)");
  }
  for (const TensorRef& t : tensors) {
    const Entry& e = by_name.at(t.name);
    std::memcpy(t.data, bytes.data() + e.offset, e.count * DTypeSize(e.dtype));
  }
  return Status::Ok();
}

Result<std::vector<std::int64_t>> LoadCheckpointWords(const std::string& path,
                                                      const std::string& name) {
  std::string bytes;
  std::vector<std::pair<std::string, Entry>> index;
  if (Status s = ReadVerified(path, &bytes, &index); !s.ok()) return s;
  for (const auto& [n, e] : index) {
    if (n != name) continue;
    if (e.dtype != DType::kI64)
      return FailedPrecondition("checkpoint '" + path + "': tensor '" + name + "' is " +
                                DTypeName(e.dtype) + ", expected i64");
    std::vector<std::int64_t> words(e.count);
    std::memcpy(words.data(), bytes.data() + e.offset, e.count * sizeof(std::int64_t));
    return words;
  }
  return FailedPrecondition("checkpoint '" + path + "' has no tensor '" + name + "'");
}

Result<std::vector<std::string>> ListCheckpoint(const std::string& path) {
  std::string bytes;
  std::vector<std::pair<std::string, Entry>> index;
  if (Status s = ReadVerified(path, &bytes, &index); !s.ok()) return s;
  std::vector<std::string> names;
  for (auto& [name, e] : index) names.push_back(name);
  return names;
}

}  // namespace tailsafe::core
