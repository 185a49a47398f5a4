// Flat byte records: arrays appended at 8-byte alignment into one buffer, and read back as views that point into
// it (no copy). What lets the motion library keep its derived clips in one block of memory that every process
// of a machine can map read-only (library_store.h).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "envs/common/error.h"

namespace mimicpool {

// A read-only array inside a record's buffer; valid while the buffer lives.
template <class T>
struct ArrayView {
  const T* ptr = nullptr;
  size_t n = 0;
  const T& operator[](size_t i) const { return ptr[i]; }
  size_t size() const { return n; }
  bool empty() const { return n == 0; }
  const T* data() const { return ptr; }
  const T* begin() const { return ptr; }
  const T* end() const { return ptr + n; }
};

class ByteWriter {
 public:
  template <class T>
  void Put(const T& value) {
    Array(&value, 1);
  }
  template <class T>
  void Array(const T* values, size_t n) {
    const size_t at = bytes_.size();
    bytes_.resize(at + Padded(n * sizeof(T)), 0);
    if (n) std::memcpy(bytes_.data() + at, values, n * sizeof(T));
  }
  template <class T>
  void Array(const std::vector<T>& values) {
    Put<uint64_t>(values.size());
    Array(values.data(), values.size());
  }
  void String(const std::string& s) {
    Put<uint64_t>(s.size());
    Array(s.data(), s.size());
  }
  std::vector<char>& bytes() { return bytes_; }
  static size_t Padded(size_t n) { return (n + 7) / 8 * 8; }

 private:
  std::vector<char> bytes_;
};

// Reads what a ByteWriter wrote; every read is bounds-checked, and a short or damaged buffer is an Error naming
// `what` (the file) and the field.
class ByteReader {
 public:
  ByteReader(const char* data, size_t size, std::string what) : p_(data), end_(data + size), what_(std::move(what)) {}
  template <class T>
  T Get(const char* field) {
    T value;
    std::memcpy(&value, Take(sizeof(T), field), sizeof(T));
    return value;
  }
  // An array whose length the writer stored (ByteWriter::Array(vector)).
  template <class T>
  ArrayView<T> Array(const char* field) {
    const uint64_t n = Get<uint64_t>(field);
    if (n > static_cast<uint64_t>(end_ - p_) / sizeof(T)) Fail(field);
    return {reinterpret_cast<const T*>(Take(n * sizeof(T), field)), static_cast<size_t>(n)};
  }
  std::string String(const char* field) {
    const ArrayView<char> v = Array<char>(field);
    return std::string(v.begin(), v.end());
  }
  const char* position() const { return p_; }
  size_t left() const { return static_cast<size_t>(end_ - p_); }

 private:
  const char* Take(size_t n, const char* field) {
    const size_t padded = ByteWriter::Padded(n);
    if (padded > left()) Fail(field);
    const char* at = p_;
    p_ += padded;
    return at;
  }
  [[noreturn]] void Fail(const char* field) const {
    throw Error(what_ + ": truncated or damaged at '" + field + "' (" + std::to_string(left()) + " bytes left)");
  }
  const char* p_;
  const char* end_;
  std::string what_;
};

}  // namespace mimicpool
