// The HDF5 C API with ownership and errors that say what failed: the helpers behind every HDF5 file
// mimicpool writes (motion datasets, the AMO dataset, the AMO module's weights). `where`/`what` arguments
// prefix every message (a file name, a group, a field).
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace mimicpool {
namespace h5 {

// Rows per chunk: large enough for deflate to work well, small enough that a short clip is one chunk.
constexpr hsize_t kChunkRows = 1024;
// Refuse arrays above this many values instead of attempting a huge allocation for a corrupt header.
constexpr hsize_t kMaxValues = hsize_t{1} << 31;

// Owns one HDF5 identifier and closes it with the matching H5*close on every path, exceptions included.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Handle(Handle&& other) noexcept : id_(other.id_), closer_(other.closer_) { other.id_ = H5I_INVALID_HID; }
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      Close();
      id_ = other.id_;
      closer_ = other.closer_;
      other.id_ = H5I_INVALID_HID;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { Close(); }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes now and returns the result: closing a file flushes it, so a full disk is reported here.
  herr_t Close() {
    herr_t result = 0;
    if (id_ >= 0) result = closer_(id_);
    id_ = H5I_INVALID_HID;
    return result;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

// Turns off HDF5's printing of its error stack (our errors say what failed) and restores it on exit.
// The setting is per thread in a thread-safe HDF5 build, so it is made on every call.
class SilenceHdf5Errors {
 public:
  SilenceHdf5Errors() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~SilenceHdf5Errors() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  SilenceHdf5Errors(const SilenceHdf5Errors&) = delete;
  SilenceHdf5Errors& operator=(const SilenceHdf5Errors&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// Throws Error(what), with the most specific message from HDF5's error stack appended (e.g. "truncated
// file: eof = ..."), which is what tells a user why the library refused.
[[noreturn]] void Fail(const std::string& what);
hid_t CheckId(hid_t id, const std::string& what);
void CheckOk(herr_t status, const std::string& what);

// Writing.
// Variable-length UTF-8 strings: h5py reads them as str, h5dump prints them as quoted text.
Handle StringType(const std::string& what);
// Object-creation properties with modification times off, so the same contents give the same bytes.
Handle CreationProperties(hid_t cls, const std::string& what);
void WriteStringAttribute(hid_t obj, const char* name, const std::string& value, const std::string& where);
// A 1-D array of strings; an empty list is a (0,)-shaped array, which h5py reads back as empty.
void WriteStringListAttribute(hid_t obj, const char* name, const std::vector<std::string>& values,
                              const std::string& where);
void WriteDoubleAttribute(hid_t obj, const char* name, double value, const std::string& where);
void WriteInt32Attribute(hid_t obj, const char* name, int32_t value, const std::string& where);
// A 1-D dataset of strings (an attribute's header space would limit the count).
void WriteStringListDataset(hid_t loc, const char* name, const std::vector<std::string>& values,
                            const std::string& where);
// Writes a row-major (rows, cols) float64 dataset, chunked and deflated when the filter is available.
// Returns the open dataset so the caller can attach attributes.
Handle WriteMatrix(hid_t group, const char* name, const std::vector<double>& data, hsize_t cols,
                   const std::string& where);

// Writes a whole HDF5 file atomically (temporary file renamed): the root group with its `format` and
// `format_version` attributes, then `write(root, where)` for the rest; closing errors (a full disk) are reported.
void WriteFormatFile(const std::string& path, const std::string& format, int32_t version,
                     const std::function<void(hid_t root, const std::string& where)>& write);

// Reading.
// An attribute or a dataset: the two kinds of HDF5 object that hold values.
struct ValueSource {
  hid_t id;
  bool is_attribute;
  hid_t Type() const { return is_attribute ? H5Aget_type(id) : H5Dget_type(id); }
  hid_t Space() const { return is_attribute ? H5Aget_space(id) : H5Dget_space(id); }
  herr_t Read(hid_t mem_type, void* buf) const {
    return is_attribute ? H5Aread(id, mem_type, buf) : H5Dread(id, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
  }
};

// Reads a scalar or 1-D array of strings, variable- or fixed-length (h5py writes both), in any encoding
// label. An empty array of any type (h5py's `attrs["tags"] = []`) reads as an empty list.
std::vector<std::string> ReadStrings(const ValueSource& src, const std::string& what);
// Opens attribute `name` of `obj`; an invalid handle when there is none.
Handle OpenAttribute(hid_t obj, const char* name, const std::string& what);
Handle RequireAttribute(hid_t obj, const char* name, const std::string& where);
std::string ReadOneString(hid_t attr, const std::string& what);
// Optional string attribute: `fallback` when absent.
std::string ReadStringAttribute(hid_t obj, const char* name, const std::string& fallback, const std::string& where);
// A scalar attribute; integers are accepted where a float is stored.
double ReadDoubleAttribute(hid_t attr, const std::string& what);
int ReadIntAttribute(hid_t attr, const std::string& what);
// Opens dataset `name` of `group` and checks it is a 2-D float array with `cols` columns (`meaning` says
// what the columns are, for the error). Sets *rows.
Handle OpenMatrix(hid_t group, const char* name, hsize_t cols, const std::string& meaning, const std::string& where,
                  hsize_t* rows);
std::vector<double> ReadMatrix(hid_t dset, hsize_t rows, hsize_t cols, const std::string& what);

}  // namespace h5
}  // namespace mimicpool
