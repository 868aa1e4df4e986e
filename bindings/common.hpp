#pragma once
//! \file common.hpp
//! Shared pieces of the safetrack Python bindings: array-like and obstacle-sequence arguments
//! converted inside the bound functions with the argument's name (as_pose, as_vec2, as_doubles,
//! as_vector, as_obstacles: a wrong shape is a TypeError, a non-finite value where it is refused
//! a ValueError, both naming the function and the argument), the pose caster, value-type
//! helpers (repr, pickle, ==) and the wrap_X declarations called from module.cpp.

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/typing.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <optional>
#include <cstddef>
#include <cstring>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "safetrack/safetrack.hpp"

namespace py = pybind11;

namespace safetrack_py {

using safetrack::Vec2;

//! A sequence of Obstacle objects (list, tuple, any sequence) or None, copied contiguously.
struct ObstaclesIn {
  std::vector<safetrack::Obstacle> v;
  safetrack::Span<safetrack::Obstacle> span() const { return {v.data(), v.size()}; }
};

//! A reference trajectory argument: a Trajectory or any of the types it holds.
struct TrajectoryIn {
  safetrack::Trajectory value;
};

//! A reference-trajectory argument as given, converted by as_trajectory (a named TypeError);
//! the stub shows the trajectory types it accepts.
struct TrajectoryArg {
  py::object obj;
};

//! Read exactly n doubles from a list/tuple, a float64 buffer (numpy fast path) or, when
//! `convert` is set, anything numpy.asarray(dtype=float) accepts. Returns false on mismatch.
inline bool load_doubles(py::handle src, bool convert, double* out, std::size_t n) {
  PyObject* o = src.ptr();
  if (o == nullptr) return false;
  if (PyList_Check(o) || PyTuple_Check(o)) {
    const Py_ssize_t size = PyList_Check(o) ? PyList_GET_SIZE(o) : PyTuple_GET_SIZE(o);
    if (size != static_cast<Py_ssize_t>(n)) return false;
    for (std::size_t i = 0; i < n; ++i) {
      PyObject* it = PyList_Check(o) ? PyList_GET_ITEM(o, i) : PyTuple_GET_ITEM(o, i);
      if (PyFloat_Check(it)) {
        out[i] = PyFloat_AS_DOUBLE(it);
      } else {
        if (PyUnicode_Check(it) || PyBytes_Check(it) || it == Py_None) return false;
        const double d = PyFloat_AsDouble(it);
        if (d == -1.0 && PyErr_Occurred()) {
          PyErr_Clear();
          return false;
        }
        out[i] = d;
      }
    }
    return true;
  }
  if (PyObject_CheckBuffer(o)) {
    Py_buffer view;
    if (PyObject_GetBuffer(o, &view, PyBUF_RECORDS_RO) == 0) {
      const char* f = view.format ? view.format : "B";
      if (*f == '<' || *f == '=' || *f == '@') ++f;
      const bool ok = view.ndim == 1 && view.shape[0] == static_cast<Py_ssize_t>(n) &&
                      view.itemsize == sizeof(double) && f[0] == 'd' && f[1] == '\0';
      if (ok) {
        const char* base = static_cast<const char*>(view.buf);
        for (std::size_t i = 0; i < n; ++i)
          std::memcpy(&out[i], base + static_cast<Py_ssize_t>(i) * view.strides[0],
                      sizeof(double));
      }
      PyBuffer_Release(&view);
      if (ok) return true;
    } else {
      PyErr_Clear();
    }
  }
  if (!convert || PyUnicode_Check(o) || PyBytes_Check(o)) return false;
  auto arr = py::array_t<double, py::array::forcecast>::ensure(src);
  if (!arr) {
    PyErr_Clear();
    return false;
  }
  if (arr.ndim() != 1 || arr.shape(0) != static_cast<py::ssize_t>(n)) return false;
  auto r = arr.unchecked<1>();
  for (std::size_t i = 0; i < n; ++i) out[i] = r(static_cast<py::ssize_t>(i));
  return true;
}

//! An array-like argument as given (any object; typed numpy.typing.ArrayLike in the stubs). The
//! bound function converts it with as_pose / as_vec2 / as_doubles, which know the function's
//! and the argument's names: a global caster cannot, and pybind11's "incompatible function
//! arguments" names neither.
struct ArrayLike {
  py::object obj;
};

//! Whether a converted argument must be finite (ValueError otherwise). Functions whose contract
//! reports non-finite input another way (Controller.step / evaluate: the invalid_input status;
//! the pure math functions: NaN in, NaN out) take any values.
enum class Finite { any, required };

//! An obstacle-sequence argument as given, converted by as_obstacles (named errors). The stub
//! type is Sequence[Obstacle], with "| None" when None (no obstacles) is allowed.
template <bool AllowNone>
struct ObstaclesArg {
  py::object obj;
};

//! What was passed, for an error message: "shape (2,)", "shape (3, 1)", "str", "None".
inline std::string describe_array_like(py::handle h) {
  PyObject* o = h.ptr();
  if (o == nullptr || o == Py_None) return "None";
  if (!PyUnicode_Check(o) && !PyBytes_Check(o)) {
    auto arr = py::array_t<double, py::array::forcecast>::ensure(h);
    if (arr && arr.ndim() > 0) {
      std::string s = "shape (";
      for (py::ssize_t i = 0; i < arr.ndim(); ++i)
        s += std::to_string(arr.shape(i)) + (arr.ndim() == 1 ? "," : i + 1 < arr.ndim() ? ", " : "");
      return s + ")";
    }
    PyErr_Clear();
  }
  return py::str(py::type::handle_of(h).attr("__name__")).cast<std::string>();
}

//! Convert an array-like argument to n doubles: TypeError for a wrong shape or type, ValueError
//! for a non-finite value when `finite` is required; both name the function and the argument:
//! "simulate(): initial_pose must be a sequence of 3 finite numbers (x, y, phi), got shape (2,)".
//! `components` names the entries, e.g. "(x, y, phi)" (may be empty).
inline void load_named(py::handle h, double* out, std::size_t n, const char* fn, const char* name,
                       const char* components, Finite finite) {
  const bool need_finite = finite == Finite::required;
  const auto expected = [&]() {
    std::string s = std::string(fn) + ": " + name + " must be a sequence of " + std::to_string(n) +
                    (need_finite ? " finite numbers" : " numbers");
    if (components != nullptr && *components != '\0') s += std::string(" ") + components;
    return s;
  };
  if (!load_doubles(h, true, out, n)) throw py::type_error(expected() + ", got " + describe_array_like(h));
  if (!need_finite) return;
  for (std::size_t i = 0; i < n; ++i) {
    if (std::isfinite(out[i])) continue;
    std::string got = "[";
    for (std::size_t k = 0; k < n; ++k)
      got += (k ? ", " : "") + py::repr(py::float_(out[k])).cast<std::string>();
    throw py::value_error(expected() + ", got " + got + "]");
  }
}

inline safetrack::Pose as_pose(const ArrayLike& a, const char* fn, const char* name,
                               Finite finite = Finite::required) {
  double v[3];
  load_named(a.obj, v, 3, fn, name, "(x, y, phi)", finite);
  return safetrack::Pose{v[0], v[1], v[2]};
}

inline Vec2 as_vec2(const ArrayLike& a, const char* fn, const char* name,
                    Finite finite = Finite::required) {
  double v[2];
  load_named(a.obj, v, 2, fn, name, "", finite);
  return Vec2(v[0], v[1]);
}

template <std::size_t N>
std::array<double, N> as_doubles(const ArrayLike& a, const char* fn, const char* name,
                                 const char* components, Finite finite = Finite::required) {
  std::array<double, N> v{};
  load_named(a.obj, v.data(), N, fn, name, components, finite);
  return v;
}

//! A 1-D float array argument (any array-like; a contiguous copy when needed): TypeError naming
//! the argument otherwise.
using ContiguousArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
inline ContiguousArray as_vector(const py::object& a, const char* fn, const char* name) {
  PyObject* o = a.ptr();
  if (o != Py_None && !PyUnicode_Check(o) && !PyBytes_Check(o)) {
    ContiguousArray arr = ContiguousArray::ensure(a);
    if (arr && arr.ndim() == 1) return arr;
    if (!arr) PyErr_Clear();
  }
  throw py::type_error(std::string(fn) + ": " + name + " must be a 1-D sequence of numbers, got " +
                       describe_array_like(a));
}

inline py::array_t<double> to_array(std::initializer_list<double> values) {
  py::array_t<double> a(static_cast<py::ssize_t>(values.size()));
  double* p = a.mutable_data();
  for (double v : values) *p++ = v;
  return a;
}

template <class It>
py::array_t<double> to_array(It first, std::size_t n) {
  py::array_t<double> a(static_cast<py::ssize_t>(n));
  double* p = a.mutable_data();
  for (std::size_t i = 0; i < n; ++i) p[i] = static_cast<double>(first[i]);
  return a;
}

inline py::array_t<bool> to_bool_array(const std::uint8_t* first, std::size_t n) {
  py::array_t<bool> a(static_cast<py::ssize_t>(n));
  bool* p = a.mutable_data();
  for (std::size_t i = 0; i < n; ++i) p[i] = first[i] != 0;
  return a;
}

inline void set_readonly(py::array& a) {
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
}

//! Python-style repr of a value, for __repr__ of the value types.
inline std::string fmt_value(double v) { return py::repr(py::float_(v)).cast<std::string>(); }
inline std::string fmt_value(bool v) { return v ? "True" : "False"; }
inline std::string fmt_value(int v) { return std::to_string(v); }
inline std::string fmt_value(std::size_t v) { return std::to_string(v); }
inline std::string fmt_value(std::uint32_t v) { return std::to_string(v); }
inline std::string fmt_value(const Vec2& v) {
  return "[" + fmt_value(v.x()) + ", " + fmt_value(v.y()) + "]";
}
template <std::size_t N>
std::string fmt_value(const std::array<double, N>& a) {
  std::string s = "[";
  for (std::size_t i = 0; i < N; ++i) s += (i ? ", " : "") + fmt_value(a[i]);
  return s + "]";
}
template <class V>
std::string fmt_value(const V& v) {
  if constexpr (std::is_enum_v<V>) {
    return py::str(py::cast(v)).template cast<std::string>();
  } else {
    return py::repr(py::cast(v)).template cast<std::string>();
  }
}

//! Equality used by the value types' __eq__ (dynamic Eigen vectors compare sizes first).
template <class V>
bool values_equal(const V& a, const V& b) {
  return a == b;
}
inline bool values_equal(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() && a == b;
}
inline bool values_equal(const safetrack::PerformanceParams& a,
                         const safetrack::PerformanceParams& b) {
  return a.rho_0 == b.rho_0 && a.rho_inf == b.rho_inf && a.mu == b.mu &&
         a.delta_r == b.delta_r && a.delta_l == b.delta_l;
}

//! Result of a value type's __eq__: a bool, or NotImplemented for another type (typed `bool`).
struct EqResult {
  int value = 2;  // 0 false, 1 true, 2 NotImplemented
};

//! A named data member of T, with its docstring.
template <class T, class M>
struct Field {
  const char* name;
  M T::*ptr;
  const char* doc;
};
template <class T, class M>
Field<T, M> field(const char* name, M T::*ptr, const char* doc) {
  return {name, ptr, doc};
}

//! One read-write attribute; a 2-vector (Eigen) member is set from any array-like of 2 numbers,
//! with an error naming the attribute ("Obstacle.position: position must be ...").
template <class T, class M>
void def_field(py::class_<T>& cls, const std::string& type_name, const Field<T, M>& f) {
  if constexpr (std::is_same_v<M, Vec2>) {
    const auto pm = f.ptr;
    const std::string fn = type_name + "." + f.name;
    const std::string name = f.name;
    cls.def_property(
        f.name, [pm](const T& self) -> const Vec2& { return self.*pm; },
        [pm, fn, name](T& self, const ArrayLike& v) {
          self.*pm = as_vec2(v, fn.c_str(), name.c_str(), Finite::any);
        },
        f.doc);
  } else {
    cls.def_readwrite(f.name, f.ptr, f.doc);
  }
}

//! Read-write fields plus __repr__ (every field), __eq__, __copy__/__deepcopy__ and pickle
//! (a tuple of the fields in declaration order) for a plain struct T.
//! With Repr = false the caller defines its own __repr__ (a second def would only add an
//! overload that is never reached).
template <bool Repr = true, class T, class... M>
void def_value_type(py::class_<T>& cls, const char* type_name, Field<T, M>... fs) {
  const std::string tname = type_name;
  (def_field(cls, tname, fs), ...);
  if constexpr (Repr) cls.def(
      "__repr__",
      [tname, fs...](const T& self) {
        std::string s = tname + "(";
        bool first = true;
        ((s += (first ? "" : ", ") + std::string(fs.name) + "=" + fmt_value(self.*(fs.ptr)),
          first = false),
         ...);
        return s + ")";
      },
      "Readable representation listing every field.");
  cls.def(
      "__eq__",
      [fs...](const T& a, const py::object& other) {
        if (!py::isinstance<T>(other)) return EqResult{2};
        const T& b = other.cast<const T&>();
        return EqResult{(... && values_equal(a.*(fs.ptr), b.*(fs.ptr))) ? 1 : 0};
      },
      py::arg("other"), "Field-wise equality (NotImplemented for other types).");
  cls.def("__copy__", [](const T& self) { return T(self); });
  cls.def(
      "__deepcopy__", [](const T& self, py::dict) { return T(self); }, py::arg("memo"));
  cls.def(py::pickle(
      [fs...](const T& self) { return py::make_tuple(py::cast(self.*(fs.ptr))...); },
      [tname, fs...](const py::tuple& t) {
        constexpr std::size_t n = sizeof...(M);
        if (t.size() != n)
          throw std::invalid_argument(tname + ": pickled state has " + std::to_string(t.size()) +
                                      " fields, expected " + std::to_string(n));
        T v{};
        std::size_t i = 0;
        ((v.*(fs.ptr) = t[i++].template cast<M>()), ...);
        return v;
      }));
}

//! Resolve an enum given as the enum itself or as the name of one of its values.
template <class E>
E enum_from(const std::variant<E, std::string>& v, const char* param) {
  if (const E* e = std::get_if<E>(&v)) return *e;
  const std::string& s = std::get<std::string>(v);
  py::dict members = py::type::of(py::cast(E{})).attr("__members__");
  if (members.contains(s)) return members[py::str(s)].template cast<E>();
  std::string allowed;
  for (auto item : members) {
    if (!allowed.empty()) allowed += ", ";
    allowed += item.first.cast<std::string>();
  }
  throw py::value_error(std::string(param) + " = '" + s +
                        "' is not a valid name; allowed: " + allowed);
}

//! A copy of the controller's diagnostics with per-obstacle vectors cut to n_obstacles.
struct DiagnosticsSnapshot {
  safetrack::Diagnostics d;
  explicit DiagnosticsSnapshot(const safetrack::Diagnostics& src) : d(0) {
    const std::size_t n = src.n_obstacles;
    d.t = src.t;
    d.pose = src.pose;
    d.err[0] = src.err[0];
    d.err[1] = src.err[1];
    d.phi_d = src.phi_d;
    d.phi_d_dot = src.phi_d_dot;
    d.tau = src.tau;
    d.a_surge = src.a_surge;
    d.u_star = src.u_star;
    d.w_star = src.w_star;
    d.w_opt = src.w_opt;
    d.u = src.u;
    d.w = src.w;
    d.filter = src.filter;
    d.status = src.status;
    d.n_obstacles = n;
    d.h.assign(src.h.begin(), src.h.begin() + static_cast<std::ptrdiff_t>(n));
    d.a.assign(src.a.begin(), src.a.begin() + static_cast<std::ptrdiff_t>(n));
    d.b.assign(src.b.begin(), src.b.begin() + static_cast<std::ptrdiff_t>(n));
    d.distance.assign(src.distance.begin(), src.distance.begin() + static_cast<std::ptrdiff_t>(n));
    d.tau_o.assign(src.tau_o.begin(), src.tau_o.begin() + static_cast<std::ptrdiff_t>(n));
    d.violation.assign(src.violation.begin(),
                       src.violation.begin() + static_cast<std::ptrdiff_t>(n));
    d.active.assign(src.active.begin(), src.active.begin() + static_cast<std::ptrdiff_t>(n));
    d.infeasible.assign(src.infeasible.begin(),
                        src.infeasible.begin() + static_cast<std::ptrdiff_t>(n));
  }
};

void wrap_status(py::module_& m);
void wrap_params(py::module_& m);
void wrap_obstacle(py::module_& m);
void wrap_trajectory(py::module_& m);
void wrap_functions(py::module_& m);
void wrap_controller(py::module_& m);
void wrap_wheels(py::module_& m);
void wrap_simulate(py::module_& m);

}  // namespace safetrack_py

namespace pybind11 {
namespace detail {

//! Pose [x, y, phi] <-> numpy: input any array-like of 3 numbers; output ndarray (3,).
#if PYBIND11_VERSION_MAJOR >= 3
#define SAFETRACK_PY_ARRAY_IO_NAME \
  io_name("numpy.typing.ArrayLike", "numpy.typing.NDArray[numpy.float64]")
#else
#define SAFETRACK_PY_ARRAY_IO_NAME const_name("numpy.typing.ArrayLike")
#endif

template <>
struct type_caster<safetrack::Pose> {
  PYBIND11_TYPE_CASTER(safetrack::Pose, SAFETRACK_PY_ARRAY_IO_NAME);
  bool load(handle src, bool convert) {
    double v[3];
    if (!safetrack_py::load_doubles(src, convert, v, 3)) return false;
    value = safetrack::Pose{v[0], v[1], v[2]};
    return true;
  }
  static handle cast(const safetrack::Pose& p, return_value_policy, handle) {
    return safetrack_py::to_array({p.x, p.y, p.phi}).release();
  }
};

template <>
struct type_caster<safetrack_py::ArrayLike> {
  PYBIND11_TYPE_CASTER(safetrack_py::ArrayLike, const_name("numpy.typing.ArrayLike"));
  bool load(handle src, bool) {
    if (!src) return false;
    value.obj = reinterpret_borrow<object>(src);
    return true;
  }
};

template <bool AllowNone>
struct type_caster<safetrack_py::ObstaclesArg<AllowNone>> {
  PYBIND11_TYPE_CASTER(safetrack_py::ObstaclesArg<AllowNone>,
                       const_name("collections.abc.Sequence[") +
                           make_caster<safetrack::Obstacle>::name + const_name("]") +
                           const_name<AllowNone>(" | None", ""));
  bool load(handle src, bool) {
    if (!src) return false;
    value.obj = reinterpret_borrow<object>(src);
    return true;
  }
};

template <>
struct type_caster<safetrack_py::EqResult> {
  PYBIND11_TYPE_CASTER(safetrack_py::EqResult, const_name("bool"));
  bool load(handle, bool) { return false; }
  static handle cast(const safetrack_py::EqResult& r, return_value_policy, handle) {
    PyObject* o = r.value == 2 ? Py_NotImplemented : (r.value ? Py_True : Py_False);
    Py_INCREF(o);
    return o;
  }
};

template <>
struct type_caster<safetrack_py::TrajectoryIn> {
  PYBIND11_TYPE_CASTER(safetrack_py::TrajectoryIn,
                       make_caster<safetrack::Trajectory>::name + const_name(" | ") +
                           make_caster<safetrack::Sinusoid>::name + const_name(" | ") +
                           make_caster<safetrack::Line>::name + const_name(" | ") +
                           make_caster<safetrack::Circle>::name + const_name(" | ") +
                           make_caster<safetrack::Lemniscate>::name + const_name(" | ") +
                           make_caster<safetrack::SampledTrajectory>::name);
  bool load(handle src, bool) {
    // Always allow the implicit conversions registered in wrap_trajectory.cpp.
    make_caster<safetrack::Trajectory> c;
    if (!c.load(src, true)) return false;
    value.value = cast_op<const safetrack::Trajectory&>(c);
    return true;
  }
};

template <>
struct type_caster<safetrack_py::TrajectoryArg> {
  PYBIND11_TYPE_CASTER(safetrack_py::TrajectoryArg, make_caster<safetrack_py::TrajectoryIn>::name);
  bool load(handle src, bool) {
    if (!src) return false;
    value.obj = reinterpret_borrow<object>(src);
    return true;
  }
};

template <>
struct type_caster<safetrack_py::ObstaclesIn> {
  PYBIND11_TYPE_CASTER(safetrack_py::ObstaclesIn,
                       const_name("collections.abc.Sequence[") +
                           make_caster<safetrack::Obstacle>::name + const_name("] | None"));
  bool load(handle src, bool convert) {
    value.v.clear();
    if (!src) return false;
    if (src.is_none()) return true;
    PyObject* o = src.ptr();
    if (PyList_Check(o) || PyTuple_Check(o)) {
      const bool is_list = PyList_Check(o);
      const Py_ssize_t n = is_list ? PyList_GET_SIZE(o) : PyTuple_GET_SIZE(o);
      value.v.reserve(static_cast<std::size_t>(n));
      for (Py_ssize_t i = 0; i < n; ++i) {
        PyObject* it = is_list ? PyList_GET_ITEM(o, i) : PyTuple_GET_ITEM(o, i);
        make_caster<safetrack::Obstacle> c;
        if (!c.load(handle(it), convert)) return false;
        value.v.push_back(cast_op<const safetrack::Obstacle&>(c));
      }
      return true;
    }
    if (PyUnicode_Check(o) || PyBytes_Check(o) || !PySequence_Check(o)) return false;
    const Py_ssize_t n = PySequence_Size(o);
    if (n < 0) {
      PyErr_Clear();
      return false;
    }
    value.v.reserve(static_cast<std::size_t>(n));
    for (Py_ssize_t i = 0; i < n; ++i) {
      object it = reinterpret_steal<object>(PySequence_GetItem(o, i));
      if (!it) {
        PyErr_Clear();
        return false;
      }
      make_caster<safetrack::Obstacle> c;
      if (!c.load(it, convert)) return false;
      value.v.push_back(cast_op<const safetrack::Obstacle&>(c));
    }
    return true;
  }
};

}  // namespace detail
}  // namespace pybind11

namespace safetrack_py {

//! An obstacle sequence argument (see ObstaclesIn): TypeError naming the function and the
//! argument when it is not a sequence of Obstacle.
template <bool AllowNone>
ObstaclesIn as_obstacles(const ObstaclesArg<AllowNone>& a, const char* fn, const char* name) {
  const py::object& o = a.obj;
  py::detail::make_caster<ObstaclesIn> c;
  if ((!AllowNone && o.is_none()) || !c.load(o, true))
    throw py::type_error(std::string(fn) + ": " + name +
                         (AllowNone ? " must be a sequence of Obstacle (or None for none), got "
                                    : " must be a sequence of Obstacle ([] for none), got ") +
                         describe_array_like(o));
  return py::detail::cast_op<ObstaclesIn&&>(std::move(c));
}

//! A reference trajectory argument: TypeError naming the function and the argument when it is
//! not a trajectory (Sinusoid, Line, Circle, Lemniscate, SampledTrajectory or Trajectory).
inline safetrack::Trajectory as_trajectory(const TrajectoryArg& a, const char* fn,
                                           const char* name) {
  py::detail::make_caster<TrajectoryIn> c;
  if (a.obj.is_none() || !c.load(a.obj, true))
    throw py::type_error(std::string(fn) + ": " + name +
                         " must be a trajectory (Sinusoid, Line, Circle, Lemniscate, "
                         "SampledTrajectory or Trajectory), got " +
                         py::str(py::type::handle_of(a.obj).attr("__name__")).cast<std::string>());
  return py::detail::cast_op<TrajectoryIn&&>(std::move(c)).value;
}

}  // namespace safetrack_py
