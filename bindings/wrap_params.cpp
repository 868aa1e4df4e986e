//! \file wrap_params.cpp
//! Enums (Method, SurgeLaw, TauCombination, Integrator: enums.hpp), PerformanceParams and
//! ControllerParams. Every field binding (keyword arguments, attributes, repr, ==, pickle,
//! replace, fields()) is generated from the field tables of params.hpp.

#include <deque>

#include "common.hpp"

namespace safetrack_py {

namespace {

using safetrack::BoundArray;
using safetrack::ControllerParams;
using safetrack::PerformanceParams;

template <class E>
py::enum_<E> bind_enum(py::module_& m) {
  using Info = safetrack::EnumInfo<E>;
  py::enum_<E> e(m, Info::type_name, Info::doc);
  for (const auto& v : Info::values) e.value(v.name, v.value, v.doc);
  // Also constructible from the value's name: Method("inflexible").
  e.def(py::init([](const std::string& s) {
          return enum_from<E>(std::variant<E, std::string>(s), Info::type_name);
        }),
        py::arg("name"), "Construct from the name of a value (ValueError for unknown names).");
  py::implicitly_convertible<py::str, E>();
  return e;
}

//! Docstrings built at import time; pybind11 copies them, the deque only keeps them stable.
const char* keep(std::string s) {
  static std::deque<std::string> store;
  store.push_back(std::move(s));
  return store.back().c_str();
}

// ---- per member type: Python argument type, conversion, kind and doc -------------------------

template <class M, class = void>
struct Arg {
  using type = M;
  static M get(const M& v, const char*) { return v; }
};
template <class E>
struct Arg<E, std::enable_if_t<std::is_enum_v<E>>> {
  using type = std::variant<E, std::string>;
  static E get(const type& v, const char* name) { return enum_from<E>(v, name); }
};
template <>
struct Arg<BoundArray> {  // (ControllerParams.tau_scale; validate() checks the values)
  using type = ArrayLike;
  static BoundArray get(const type& v, const char* name) {
    return as_doubles<4>(v, "ControllerParams", name, "(1r, 1l, 2r, 2l)", Finite::any);
  }
};

//! How a field is spelled in TOML files (safetrack.scenarios reads by kind).
template <class F>
std::string kind(const F& f) {
  using M = typename F::member_type;
  if constexpr (std::is_same_v<M, PerformanceParams>) return "perf";
  else if constexpr (std::is_enum_v<M>) return "enum";
  else if constexpr (std::is_same_v<M, BoundArray>) return "array4";
  else if constexpr (std::is_integral_v<M>) return "int";
  else return f.range.allows_inf() ? "number_or_inf" : "number";
}

template <class F>
std::string range_text(const F& f) {
  using M = typename F::member_type;
  if constexpr (std::is_enum_v<M>) return safetrack::enum_allowed<M>();
  else if constexpr (std::is_same_v<M, PerformanceParams>) return "see PerformanceParams.fields()";
  else if constexpr (std::is_same_v<M, BoundArray>) return f.range.str() + " each";
  else return f.range.str();
}

template <class F>
const char* doc_of(const F& f) {
  std::string d = f.doc;
  if (std::string(f.unit) != "-") d += " [" + std::string(f.unit) + "]";
  using M = typename F::member_type;
  if constexpr (std::is_enum_v<M>) {
    d += "; one of " + range_text(f) + " (" + safetrack::EnumInfo<M>::type_name + " or its name)";
  } else if constexpr (std::is_same_v<M, BoundArray>) {
    d += "; each in " + f.range.str() +
         ". Reads as a read-only ndarray (4,) copy; assign a sequence of 4 to change it.";
  } else if constexpr (!std::is_same_v<M, PerformanceParams>) {
    d += "; in " + f.range.str();
  }
  return keep(d);
}

//! The schema row of one field, for fields(): name, kind, type, default, range, unit, doc.
template <class F>
py::dict schema_row(const F& f, const typename F::owner_type& defaults) {
  using M = typename F::member_type;
  py::dict row;
  row["name"] = f.name;
  row["kind"] = kind(f);
  if constexpr (std::is_enum_v<M>) {
    row["type"] = safetrack::EnumInfo<M>::type_name;
    py::list names;
    for (const auto& v : safetrack::EnumInfo<M>::values) names.append(v.name);
    row["allowed"] = names;
    row["default"] = safetrack::enum_name(defaults.*(f.member));
  } else if constexpr (std::is_same_v<M, PerformanceParams>) {
    row["type"] = "PerformanceParams";
    row["default"] = py::cast(defaults.*(f.member));
  } else if constexpr (std::is_same_v<M, BoundArray>) {
    row["type"] = "float[4]";
    row["default"] = py::cast(defaults.*(f.member));
  } else {
    row["type"] = std::is_integral_v<M> ? "int" : "float";
    row["default"] = py::cast(defaults.*(f.member));
  }
  if constexpr (!std::is_enum_v<M> && !std::is_same_v<M, PerformanceParams>) {
    row["lo"] = f.range.lo;
    row["hi"] = f.range.hi;
    row["lo_closed"] = f.range.lo_closed;
    row["hi_closed"] = f.range.hi_closed;
  }
  row["range"] = range_text(f);
  row["unit"] = f.unit;
  row["doc"] = f.doc;
  return row;
}

//! Attribute of one field: plain read-write, enums also from names, arrays as read-only copies.
template <class T, class F>
void def_attribute(py::class_<T>& cls, const F& f) {
  using M = typename F::member_type;
  const auto pm = f.member;
  const char* name = f.name;
  if constexpr (std::is_enum_v<M>) {
    cls.def_property(
        name, [pm](const T& p) { return p.*pm; },
        [pm, name](T& p, const std::variant<M, std::string>& v) { p.*pm = enum_from<M>(v, name); },
        doc_of(f));
  } else if constexpr (std::is_same_v<M, BoundArray>) {
    cls.def_property(
        name,
        [pm](const T& p) {
          py::array a = to_array((p.*pm).begin(), 4);
          set_readonly(a);
          return py::array_t<double>(a);
        },
        [pm, name](T& p, const ArrayLike& v) { p.*pm = Arg<BoundArray>::get(v, name); },
        doc_of(f));
  } else {
    cls.def_readwrite(name, pm, doc_of(f));
  }
}

//! Keyword-only __init__ with every field of the table, defaults from T{}.
template <class T, class Table, std::size_t... I>
void def_table_init(py::class_<T>& cls, const Table& table, std::index_sequence<I...>,
                    const char* doc) {
  const T d{};
  cls.def(py::init([table](const typename Arg<typename std::tuple_element_t<
                               I, Table>::member_type>::type&... args) {
            T p{};
            ((p.*(std::get<I>(table).member) =
                  Arg<typename std::tuple_element_t<I, Table>::member_type>::get(
                      args, std::get<I>(table).name)),
             ...);
            return p;
          }),
          py::kw_only(),
          py::arg_v(std::get<I>(table).name, py::cast(d.*(std::get<I>(table).member)))..., doc);
}

//! Everything a table-declared struct gets: __init__, attributes, repr, ==, copy, pickle,
//! replace(**fields) and fields() (the schema as a list of dicts).
template <class T, class Table>
void def_table_type(py::class_<T>& cls, const char* type_name, const Table& table,
                    const char* init_doc) {
  constexpr std::size_t n = std::tuple_size_v<Table>;
  def_table_init(cls, table, std::make_index_sequence<n>{}, init_doc);
  // repr, ==, copy, pickle (a tuple of the fields in table order).
  std::apply(
      [&](const auto&... f) { def_value_type(cls, type_name, field(f.name, f.member, f.doc)...); },
      table);
  // The attributes proper (replacing def_value_type's plain ones for enums and arrays).
  safetrack::for_each_field(table, [&](const auto& f) { def_attribute(cls, f); });
  std::vector<std::string> names;
  safetrack::for_each_field(table, [&](const auto& f) { names.emplace_back(f.name); });
  const std::string tname = type_name;
  cls.def(
      "copy", [](const T& p) { return T(p); }, "A copy.");
  cls.def(
      "replace",
      [names, tname](const T& p, const py::kwargs& kwargs) {
        py::object copy = py::cast(T(p));
        for (auto item : kwargs) {
          const std::string key = item.first.cast<std::string>();
          if (std::find(names.begin(), names.end(), key) == names.end())
            throw py::type_error(tname + ".replace() got an unexpected keyword argument '" + key +
                                 "'");
          copy.attr(key.c_str()) = item.second;
        }
        return copy.cast<T>();
      },
      "A copy with the given fields changed, e.g. p.replace(alpha=1.0, method='inflexible') "
      "(TypeError for an unknown field).");
  cls.def_static(
      "fields",
      [table]() {
        const T d{};
        py::typing::List<py::typing::Dict<py::str, py::object>> rows;
        safetrack::for_each_field(table, [&](const auto& f) { rows.append(schema_row(f, d)); });
        return rows;
      },
      "The field table (params.hpp), one dict per field in declaration order: name, kind "
      "(number, number_or_inf, int, enum, array4, perf: how a TOML file spells it), type, "
      "default, range (text), lo/hi/lo_closed/hi_closed (numbers), allowed (enum names), unit, "
      "doc.");
}

}  // namespace

void wrap_params(py::module_& m) {
  bind_enum<safetrack::Method>(m);
  bind_enum<safetrack::SurgeLaw>(m);
  bind_enum<safetrack::TauCombination>(m);
  bind_enum<safetrack::Integrator>(m);

  // ---- PerformanceParams --------------------------------------------------------------------
  py::class_<PerformanceParams> perf(
      m, "PerformanceParams",
      "Parameters of one error's performance function, eq. (3):\n"
      "  rho(t) = (rho_0 - rho_inf) exp(-mu (t - t0)) + rho_inf,\n"
      "  e_r = (delta_r + s) rho - rho_inf s,  e_l = (delta_l - s) rho + rho_inf s,\n"
      "with s = sign(e(t0)). Plain struct: validated by ControllerParams.validate() / Controller.");
  {
    // Positional too (PerformanceParams(13, 0.5, 0.2, 0.6, 0.6)), unlike ControllerParams.
    const PerformanceParams d{};
    perf.def(py::init([](double rho_0, double rho_inf, double mu, double delta_r, double delta_l) {
               return PerformanceParams{rho_0, rho_inf, mu, delta_r, delta_l};
             }),
             py::arg("rho_0") = d.rho_0, py::arg("rho_inf") = d.rho_inf, py::arg("mu") = d.mu,
             py::arg("delta_r") = d.delta_r, py::arg("delta_l") = d.delta_l,
             "Create performance parameters (not validated here).");
    static_assert(safetrack::field_count(safetrack::kPerformanceParamFields) == 5,
                  "update the positional PerformanceParams constructor");
  }
  std::apply(
      [&](const auto&... f) {
        def_value_type(perf, "PerformanceParams", field(f.name, f.member, doc_of(f))...);
      },
      safetrack::kPerformanceParamFields);
  perf.def_static(
      "fields",
      []() {
        const PerformanceParams d{};
        py::typing::List<py::typing::Dict<py::str, py::object>> rows;
        safetrack::for_each_field(safetrack::kPerformanceParamFields,
                                  [&](const auto& f) { rows.append(schema_row(f, d)); });
        return rows;
      },
      "The field table, one dict per field (see ControllerParams.fields()); rho_0 must also "
      "exceed rho_inf, and delta_r + delta_l > 0.");

  // ---- ControllerParams ---------------------------------------------------------------------
  py::class_<ControllerParams> cp(
      m, "ControllerParams",
      "Controller parameters (defaults: the paper's section A values). Plain struct: constructing "
      "does not validate; validate() or Controller(params) raise ValueError naming the "
      "parameter, its value and the allowed range. Enum fields also accept their names. The "
      "fields are declared once in a table (params.hpp): ControllerParams.fields().");
  def_table_type(cp, "ControllerParams", safetrack::kControllerParamFields,
                 "Create parameters; every field is a keyword argument with the C++ default (not "
                 "validated here).");
  cp.def(
      "validate", [](const ControllerParams& p) { safetrack::validate(p); },
      "Raise ValueError naming the first invalid parameter, its value and the allowed range.");
}

}  // namespace safetrack_py
