#include "motion_data/h5_io.h"

#include <algorithm>
#include <cstring>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool {
namespace h5 {
namespace {

constexpr int kDeflateLevel = 4;

herr_t KeepInnermostMessage(unsigned /*n*/, const H5E_error2_t* err, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (out->empty() && err->desc && *err->desc) *out = err->desc;
  return 0;
}

void WriteAttribute(hid_t obj, const char* name, hid_t file_type, hid_t mem_type, hid_t space, const void* buf,
                    const std::string& what) {
  Handle attr(CheckId(H5Acreate2(obj, name, file_type, space, H5P_DEFAULT, H5P_DEFAULT),
                      what + ": cannot create the attribute"),
              H5Aclose);
  // An attribute with no elements has nothing to write (and HDF5 refuses a null buffer).
  if (buf) CheckOk(H5Awrite(attr.get(), mem_type, buf), what + ": cannot write the attribute");
}

// Frees the strings HDF5 allocated for a variable-length read, also when copying them out throws.
class VlenBuffer {
 public:
  VlenBuffer(size_t n, hid_t mem_type, hid_t space) : data_(n, nullptr), mem_type_(mem_type), space_(space) {}
  ~VlenBuffer() {
    if (read_) H5Dvlen_reclaim(mem_type_, space_, H5P_DEFAULT, data_.data());
  }
  VlenBuffer(const VlenBuffer&) = delete;
  VlenBuffer& operator=(const VlenBuffer&) = delete;
  char** data() { return data_.data(); }
  void set_read() { read_ = true; }
  const std::vector<char*>& strings() const { return data_; }

 private:
  std::vector<char*> data_;
  hid_t mem_type_;
  hid_t space_;
  bool read_ = false;
};

// Checks that an attribute holds exactly one number; integers are accepted where a float is stored.
void CheckScalarNumber(hid_t attr, bool integer_only, const std::string& what) {
  Handle type(CheckId(H5Aget_type(attr), what + ": cannot read the type"), H5Tclose);
  Handle space(CheckId(H5Aget_space(attr), what + ": cannot read the shape"), H5Sclose);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls != H5T_INTEGER && (integer_only || cls != H5T_FLOAT))
    throw Error(what + (integer_only ? ": expected an integer" : ": expected a number"));
  if (H5Sget_simple_extent_npoints(space.get()) != 1) throw Error(what + ": expected a single value");
}

}  // namespace

// Throws Error(what), with the most specific message from HDF5's error stack appended (e.g. "truncated
// file: eof = ..."), which is what tells a user why the library refused.
[[noreturn]] void Fail(const std::string& what) {
  std::string detail;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, KeepInnermostMessage, &detail);
  H5Eclear2(H5E_DEFAULT);
  throw Error(detail.empty() ? what : what + " (HDF5: " + detail + ")");
}

hid_t CheckId(hid_t id, const std::string& what) {
  if (id < 0) Fail(what);
  return id;
}

void CheckOk(herr_t status, const std::string& what) {
  if (status < 0) Fail(what);
}

// Variable-length UTF-8 strings: h5py reads them as str, h5dump prints them as quoted text.
Handle StringType(const std::string& what) {
  Handle type(CheckId(H5Tcopy(H5T_C_S1), what + ": cannot create the string type"), H5Tclose);
  CheckOk(H5Tset_size(type.get(), H5T_VARIABLE), what + ": cannot create the string type");
  CheckOk(H5Tset_cset(type.get(), H5T_CSET_UTF8), what + ": cannot create the string type");
  return type;
}

// Object-creation properties with modification times off, so the same dataset gives the same bytes.
Handle CreationProperties(hid_t cls, const std::string& what) {
  Handle plist(CheckId(H5Pcreate(cls), what + ": cannot create a property list"), H5Pclose);
  CheckOk(H5Pset_obj_track_times(plist.get(), 0), what + ": cannot set the creation properties");
  return plist;
}

void WriteStringAttribute(hid_t obj, const char* name, const std::string& value, const std::string& where) {
  const std::string what = where + name;
  Handle type = StringType(what);
  Handle space(CheckId(H5Screate(H5S_SCALAR), what + ": cannot create the dataspace"), H5Sclose);
  const char* data = value.c_str();
  WriteAttribute(obj, name, type.get(), type.get(), space.get(), &data, what);
}

// A 1-D array of strings; an empty list is a (0,)-shaped array, which h5py reads back as empty.
void WriteStringListAttribute(hid_t obj, const char* name, const std::vector<std::string>& values,
                              const std::string& where) {
  const std::string what = where + name;
  Handle type = StringType(what);
  const hsize_t dims[1] = {values.size()};
  Handle space(CheckId(H5Screate_simple(1, dims, nullptr), what + ": cannot create the dataspace"), H5Sclose);
  std::vector<const char*> data;
  for (const std::string& v : values) data.push_back(v.c_str());
  WriteAttribute(obj, name, type.get(), type.get(), space.get(), data.empty() ? nullptr : data.data(), what);
}

void WriteDoubleAttribute(hid_t obj, const char* name, double value, const std::string& where) {
  const std::string what = where + name;
  Handle space(CheckId(H5Screate(H5S_SCALAR), what + ": cannot create the dataspace"), H5Sclose);
  WriteAttribute(obj, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, space.get(), &value, what);
}

void WriteInt32Attribute(hid_t obj, const char* name, int32_t value, const std::string& where) {
  const std::string what = where + name;
  Handle space(CheckId(H5Screate(H5S_SCALAR), what + ": cannot create the dataspace"), H5Sclose);
  WriteAttribute(obj, name, H5T_STD_I32LE, H5T_NATIVE_INT32, space.get(), &value, what);
}

// A 1-D dataset of strings (used for clip_order: an attribute's header space would limit the clip count).
void WriteStringListDataset(hid_t loc, const char* name, const std::vector<std::string>& values,
                            const std::string& where) {
  const std::string what = where + name;
  Handle type = StringType(what);
  const hsize_t dims[1] = {values.size()};
  Handle space(CheckId(H5Screate_simple(1, dims, nullptr), what + ": cannot create the dataspace"), H5Sclose);
  Handle dcpl = CreationProperties(H5P_DATASET_CREATE, what);
  Handle dset(CheckId(H5Dcreate2(loc, name, type.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                      what + ": cannot create the dataset"),
              H5Dclose);
  if (values.empty()) return;
  std::vector<const char*> data;
  for (const std::string& v : values) data.push_back(v.c_str());
  CheckOk(H5Dwrite(dset.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()),
          what + ": cannot write the dataset");
}

// Writes a row-major (rows, cols) float64 dataset, chunked and deflated when the filter is available.
// Returns the open dataset so the caller can attach attributes.
Handle WriteMatrix(hid_t group, const char* name, const std::vector<double>& data, hsize_t cols,
                   const std::string& where) {
  const std::string what = where + name;
  const hsize_t rows = cols ? data.size() / cols : 0;
  const hsize_t dims[2] = {rows, cols};
  Handle space(CheckId(H5Screate_simple(2, dims, nullptr), what + ": cannot create the dataspace"), H5Sclose);
  Handle dcpl = CreationProperties(H5P_DATASET_CREATE, what);
  // A chunk cannot have a zero dimension, so an empty array (no joints) stays contiguous.
  if (rows > 0 && cols > 0 && H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
    const hsize_t chunk[2] = {std::min(rows, kChunkRows), cols};
    CheckOk(H5Pset_chunk(dcpl.get(), 2, chunk), what + ": cannot set the chunk size");
    CheckOk(H5Pset_deflate(dcpl.get(), kDeflateLevel), what + ": cannot set compression");
  }
  Handle dset(CheckId(H5Dcreate2(group, name, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                      what + ": cannot create the dataset"),
              H5Dclose);
  if (!data.empty())
    CheckOk(H5Dwrite(dset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()),
            what + ": cannot write the dataset");
  return dset;
}

// Reads a scalar or 1-D array of strings, variable- or fixed-length (h5py writes both), in any encoding
// label. An empty array of any type (h5py's `attrs["tags"] = []`) reads as an empty list.
std::vector<std::string> ReadStrings(const ValueSource& src, const std::string& what) {
  Handle type(CheckId(src.Type(), what + ": cannot read the type"), H5Tclose);
  Handle space(CheckId(src.Space(), what + ": cannot read the shape"), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) Fail(what + ": cannot read the shape");
  if (rank > 1)
    throw Error(what + ": expected a string or a 1-D list of strings, got a " + std::to_string(rank) + "-D array");
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0) Fail(what + ": cannot read the shape");
  if (n == 0) return {};
  if (static_cast<hsize_t>(n) > kMaxValues)
    throw Error(what + ": implausibly many strings (" + std::to_string(n) + ")");
  if (H5Tget_class(type.get()) != H5T_STRING) throw Error(what + ": expected strings");

  const htri_t is_vlen = H5Tis_variable_str(type.get());
  const H5T_cset_t cset = H5Tget_cset(type.get());
  if (is_vlen < 0 || cset < 0) Fail(what + ": cannot read the string type");
  // The memory type keeps the file's encoding label: HDF5 does not convert between ASCII and UTF-8.
  Handle mem(CheckId(H5Tcopy(H5T_C_S1), what + ": cannot create the string type"), H5Tclose);
  CheckOk(H5Tset_cset(mem.get(), cset), what + ": cannot create the string type");
  std::vector<std::string> out;
  out.reserve(n);
  if (is_vlen) {
    CheckOk(H5Tset_size(mem.get(), H5T_VARIABLE), what + ": cannot create the string type");
    VlenBuffer buf(n, mem.get(), space.get());
    CheckOk(src.Read(mem.get(), buf.data()), what + ": cannot read the strings");
    buf.set_read();
    for (const char* s : buf.strings()) out.emplace_back(s ? s : "");
  } else {
    const size_t size = H5Tget_size(type.get());
    if (size == 0) Fail(what + ": cannot read the string type");
    CheckOk(H5Tset_size(mem.get(), size), what + ": cannot create the string type");
    CheckOk(H5Tset_strpad(mem.get(), H5T_STR_NULLPAD), what + ": cannot create the string type");
    std::vector<char> buf(static_cast<size_t>(n) * size);
    CheckOk(src.Read(mem.get(), buf.data()), what + ": cannot read the strings");
    for (hssize_t i = 0; i < n; ++i) {
      const char* s = buf.data() + i * size;
      out.emplace_back(s, strnlen(s, size));
    }
  }
  return out;
}

// Opens attribute `name` of `obj`; an invalid handle when there is none.
Handle OpenAttribute(hid_t obj, const char* name, const std::string& what) {
  const htri_t exists = H5Aexists(obj, name);
  if (exists < 0) Fail(what + ": cannot look up the attribute");
  if (!exists) return Handle();
  return Handle(CheckId(H5Aopen(obj, name, H5P_DEFAULT), what + ": cannot open the attribute"), H5Aclose);
}

Handle RequireAttribute(hid_t obj, const char* name, const std::string& where) {
  Handle attr = OpenAttribute(obj, name, where + name);
  if (!attr.valid()) throw Error(where + name + ": missing attribute");
  return attr;
}

std::string ReadOneString(hid_t attr, const std::string& what) {
  std::vector<std::string> values = ReadStrings({attr, true}, what);
  if (values.size() != 1) throw Error(what + ": expected one string, got " + std::to_string(values.size()));
  return values[0];
}

// Optional string attribute: `fallback` when absent.
std::string ReadStringAttribute(hid_t obj, const char* name, const std::string& fallback, const std::string& where) {
  Handle attr = OpenAttribute(obj, name, where + name);
  return attr.valid() ? ReadOneString(attr.get(), where + name) : fallback;
}

double ReadDoubleAttribute(hid_t attr, const std::string& what) {
  CheckScalarNumber(attr, false, what);
  double value = 0;
  CheckOk(H5Aread(attr, H5T_NATIVE_DOUBLE, &value), what + ": cannot read the attribute");
  return value;
}

int ReadIntAttribute(hid_t attr, const std::string& what) {
  CheckScalarNumber(attr, true, what);
  int value = 0;
  CheckOk(H5Aread(attr, H5T_NATIVE_INT, &value), what + ": cannot read the attribute");
  return value;
}

// Opens dataset `name` of `group` and checks it is a 2-D float array with `cols` columns (`meaning` says
// what the columns are, for the error). Sets *rows.
Handle OpenMatrix(hid_t group, const char* name, hsize_t cols, const std::string& meaning, const std::string& where,
                  hsize_t* rows) {
  const std::string what = where + name;
  const htri_t exists = H5Lexists(group, name, H5P_DEFAULT);
  if (exists < 0) Fail(what + ": cannot look up the dataset");
  if (!exists)
    throw Error(what + ": missing (expected a float64 dataset of shape (frames, " + std::to_string(cols) + "))");
  Handle dset(CheckId(H5Dopen2(group, name, H5P_DEFAULT), what + ": not a dataset"), H5Dclose);
  Handle type(CheckId(H5Dget_type(dset.get()), what + ": cannot read the type"), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_FLOAT) throw Error(what + ": expected floating-point values");
  Handle space(CheckId(H5Dget_space(dset.get()), what + ": cannot read the shape"), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) Fail(what + ": cannot read the shape");
  if (rank != 2)
    throw Error(what + ": expected a 2-D array (frames, " + std::to_string(cols) + "), got " + std::to_string(rank) +
                " dimension(s)");
  hsize_t dims[2] = {0, 0};
  if (H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0) Fail(what + ": cannot read the shape");
  if (dims[1] != cols)
    throw Error(what + ": expected " + std::to_string(cols) + " columns (" + meaning + "), got " +
                std::to_string(dims[1]));
  if (cols > 0 && dims[0] > kMaxValues / cols)
    throw Error(what + ": implausibly many frames (" + std::to_string(dims[0]) + ")");
  *rows = dims[0];
  return dset;
}

std::vector<double> ReadMatrix(hid_t dset, hsize_t rows, hsize_t cols, const std::string& what) {
  std::vector<double> out(rows * cols);
  if (!out.empty())
    CheckOk(H5Dread(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
            what + ": cannot read the values");
  return out;
}

void WriteFormatFile(const std::string& path, const std::string& format, int32_t version,
                     const std::function<void(hid_t root, const std::string& where)>& write) {
  SilenceHdf5Errors quiet;
  WriteAtomically(path, [&](const std::string& tmp) {
    Handle file(
        CheckId(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), path + ": cannot create " + tmp),
        H5Fclose);
    const std::string where = path + ": ";
    Handle root(CheckId(H5Gopen2(file.get(), "/", H5P_DEFAULT), where + "cannot open the root group"), H5Gclose);
    WriteStringAttribute(root.get(), "format", format, where);
    WriteInt32Attribute(root.get(), "format_version", version, where);
    write(root.get(), where);
    CheckOk(root.Close(), path + ": cannot close the root group");
    CheckOk(file.Close(), path + ": cannot write the file");
  });
}

}  // namespace h5
}  // namespace mimicpool
