// Numpy arrays into and out of the bindings, at a fraction of pybind11's cost.
//
// In: Eigen::Ref arguments, mapped.
// pybind11's Ref caster asks numpy for the dtype and compares it, checks the strides, and
// allocates a Map and a Ref on the heap: about 0.25 us an argument, and a control step passes
// some ninety arrays. The casters below map a numpy array that already has the Ref's layout
// (numpy's own descriptor of the scalar, the shape, contiguous in the Ref's order, writeable
// for a Ref to non-const) straight from the array's fields, in about 0.03 us. Anything else
// (a list, another dtype, a C-order matrix, a strided view) goes through pybind11's caster of
// the same Ref with any strides, then as pybind11 would have it: a Ref to const copies what
// does not fit, a Ref to non-const refuses it. Either way the body reads the same numbers.
//
// Each Ref type the bindings take is declared with HCT_ROV_FAST_REF below, before any binding
// is compiled (bindings.hpp includes this first): the declaration must be seen by every
// translation unit that binds the type.
//
// The same for std::optional<Eigen::...> arguments (HCT_ROV_FAST_OPTIONAL): None, a mapped
// array copied into the value, or pybind11's own caster of it.
//
// Out: `as_array`, an Eigen result as a new numpy array. pybind11 returns a copied Eigen
// object as a view of it then a copy of the view (two arrays), a moved one in a capsule on
// the heap; as_array makes the one array, in the layout pybind11 gives (1-D for a vector, F
// order for a column-major matrix, C order for a row-major one), writeable, owning its data.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <cstring>
#include <optional>
#include <type_traits>

namespace hct_rov {

/// The descriptor numpy gives an array of Scalar in native byte order, asked once (kept for
/// good, as numpy keeps its built-in descriptors).
template <typename Scalar>
PyObject* numpy_descriptor() {
  static PyObject* const d = pybind11::dtype::of<Scalar>().release().ptr();
  return d;
}

/// x (a plain Eigen vector or matrix) copied into a new numpy array (see the top).
template <typename Derived>
pybind11::object as_array(const Eigen::PlainObjectBase<Derived>& x) {
  using Scalar = typename Derived::Scalar;
  using pybind11::detail::npy_api;
  auto& api = npy_api::get();
  PyObject* descr = numpy_descriptor<Scalar>();
  Py_INCREF(descr);  // (PyArray_NewFromDescr steals it)
  Py_intptr_t dims[2] = {static_cast<Py_intptr_t>(x.rows()), static_cast<Py_intptr_t>(x.cols())};
  constexpr bool vector = Derived::IsVectorAtCompileTime;
  if (vector) dims[0] = static_cast<Py_intptr_t>(x.size());
  // (No data given: numpy allocates, in Fortran order when the flag is set.)
  PyObject* a = api.PyArray_NewFromDescr_(api.PyArray_Type_, descr, vector ? 1 : 2, dims,
                                          nullptr, nullptr,
                                          !vector && !Derived::IsRowMajor ? 1 : 0, nullptr);
  if (a == nullptr) throw pybind11::error_already_set();
  if (x.size() > 0)
    std::memcpy(reinterpret_cast<pybind11::detail::PyArray_Proxy*>(a)->data, x.data(),
                sizeof(Scalar) * static_cast<std::size_t>(x.size()));
  return pybind11::reinterpret_steal<pybind11::object>(a);
}

template <typename RefType>
class FastRefCaster {
  using Plain = std::remove_const_t<typename RefType::PlainObject>;
  using Scalar = typename Plain::Scalar;
  static constexpr bool kWritable = !std::is_const_v<
      std::remove_pointer_t<decltype(std::declval<RefType&>().data())>>;
  using Target = std::conditional_t<kWritable, Plain, const Plain>;
  static constexpr Eigen::Index R = Plain::RowsAtCompileTime, C = Plain::ColsAtCompileTime;
  // pybind11's own caster of this Ref with any strides, for what does not map as it lies.
  using AnyStrides = Eigen::Ref<Target, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>>;

  static bool fits(Eigen::Index want, ssize_t have) { return want == Eigen::Dynamic || want == have; }

  // A Ref is built where it stays (emplace): copying a Ref to const that holds its own copy
  // of the data would leave the copy pointing into the one destroyed.
 public:
  /// The array's fields mapped into `out` when they fit the Ref as they lie.
  static bool mapped(pybind11::handle src, std::optional<RefType>& out) {
    using pybind11::detail::npy_api;
    if (!npy_api::get().PyArray_Check_(src.ptr())) return false;
    const auto* a = reinterpret_cast<const pybind11::detail::PyArray_Proxy*>(src.ptr());
    // (Another descriptor object, another byte order say, takes the general path.)
    if (a->descr != numpy_descriptor<Scalar>()) return false;
    if (kWritable && !(a->flags & npy_api::NPY_ARRAY_WRITEABLE_)) return false;
    auto* data = reinterpret_cast<Scalar*>(a->data);
    if constexpr (Plain::IsVectorAtCompileTime) {
      constexpr Eigen::Index N = R == 1 ? C : R;
      if (a->nd != 1 || !fits(N, a->dimensions[0]) ||
          (a->dimensions[0] > 1 && a->strides[0] != static_cast<ssize_t>(sizeof(Scalar))))
        return false;
      Eigen::Map<Target> map(data, a->dimensions[0]);
      out.emplace(map);
      return true;
    } else {
      const int order = Plain::IsRowMajor ? npy_api::NPY_ARRAY_C_CONTIGUOUS_
                                          : npy_api::NPY_ARRAY_F_CONTIGUOUS_;
      if (a->nd != 2 || !fits(R, a->dimensions[0]) || !fits(C, a->dimensions[1]) ||
          !(a->flags & order))
        return false;
      Eigen::Map<Target> map(data, a->dimensions[0], a->dimensions[1]);
      out.emplace(map);
      return true;
    }
  }


 private:
  /// From pybind11's any-strides Ref: a Ref to const copies what its strides do not allow; a
  /// Ref to non-const takes only what they allow, as pybind11's caster of it would.
  static bool from(AnyStrides& any, std::optional<RefType>& out) {
    if constexpr (!kWritable) {
      out.emplace(any);
      return true;
    } else {
      using Stride = typename pybind11::detail::eigen_extract_stride<RefType>::type;
      const Eigen::Index inner = any.innerStride(), outer = any.outerStride();
      const bool inner_ok = Stride::InnerStrideAtCompileTime == Eigen::Dynamic ||
                            inner == Stride::InnerStrideAtCompileTime || any.innerSize() <= 1;
      const bool outer_ok = Plain::IsVectorAtCompileTime ||
                            Stride::OuterStrideAtCompileTime == Eigen::Dynamic ||
                            outer == Stride::OuterStrideAtCompileTime || any.outerSize() <= 1;
      if (!inner_ok || !outer_ok) return false;
      Eigen::Map<Target, 0, Stride> map(any.data(), any.rows(), any.cols(),
                                        make_stride<Stride>(outer, inner));
      out.emplace(map);
      return true;
    }
  }

  template <typename Stride>
  static Stride make_stride(Eigen::Index outer, Eigen::Index inner) {
    if constexpr (std::is_same_v<Stride, Eigen::InnerStride<Stride::InnerStrideAtCompileTime>> &&
                  Stride::InnerStrideAtCompileTime != Eigen::Dynamic) {
      return Stride();
    } else if constexpr (std::is_same_v<Stride, Eigen::OuterStride<Stride::OuterStrideAtCompileTime>>) {
      return Stride(outer);
    } else {
      return Stride(outer, inner);
    }
  }

  std::optional<RefType> value_;
  // Built only when needed: pybind11's Ref caster makes an empty numpy array as it is built
  // (its copy_or_ref), which is most of what its arguments cost.
  std::optional<pybind11::detail::type_caster<AnyStrides>> fallback_;

 public:
  static constexpr auto name = pybind11::detail::type_caster<AnyStrides>::name;

  bool load(pybind11::handle src, bool convert) {
    // (The array outlives the call: pybind11 holds the arguments until the body returns.)
    value_.reset();
    if (mapped(src, value_)) return true;
    fallback_.emplace();
    return fallback_->load(src, convert) && from(static_cast<AnyStrides&>(*fallback_), value_);
  }

  template <typename T>
  using cast_op_type = pybind11::detail::cast_op_type<T>;
  operator RefType*() { return &*value_; }  // NOLINT(google-explicit-constructor)
  operator RefType&() { return *value_; }   // NOLINT(google-explicit-constructor)
};

/// pybind11's caster of an optional Eigen value (`None` or an array, copied into Plain), with
/// an array of Plain's layout copied straight from its fields; the rest, and the way back to
/// Python, are pybind11's.
template <typename Plain>
struct FastOptionalCaster : pybind11::detail::optional_caster<std::optional<Plain>> {
  bool load(pybind11::handle src, bool convert) {
    std::optional<Eigen::Ref<const Plain>> ref;
    if (src && FastRefCaster<Eigen::Ref<const Plain>>::mapped(src, ref)) {
      this->value.emplace(*ref);
      return true;
    }
    return pybind11::detail::optional_caster<std::optional<Plain>>::load(src, convert);
  }
};

}  // namespace hct_rov

/// Route pybind11's argument casting of the Ref type `...` through hct_rov::FastRefCaster.
#define HCT_ROV_FAST_REF(...)                                                              \
  template <>                                                                              \
  struct pybind11::detail::type_caster<__VA_ARGS__> : hct_rov::FastRefCaster<__VA_ARGS__> {}

/// Route pybind11's casting of std::optional<`...`> (a plain Eigen type) through
/// hct_rov::FastOptionalCaster.
#define HCT_ROV_FAST_OPTIONAL(...)                                                         \
  template <>                                                                              \
  struct pybind11::detail::type_caster<std::optional<__VA_ARGS__>>                         \
      : hct_rov::FastOptionalCaster<__VA_ARGS__> {}
