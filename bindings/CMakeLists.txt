find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

file(GLOB SAFETRACK_BINDING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
if(NOT SAFETRACK_BINDING_SOURCES)
  message(FATAL_ERROR "safetrack: SAFETRACK_BUILD_PYTHON=ON but no bindings/*.cpp sources found")
endif()

python_add_library(_core MODULE ${SAFETRACK_BINDING_SOURCES} WITH_SOABI)
target_link_libraries(_core PRIVATE pybind11::headers safetrack::safetrack safetrack_tomlplusplus)
target_compile_definitions(_core PRIVATE SAFETRACK_VERSION_INFO=${PROJECT_VERSION})
target_compile_options(_core PRIVATE $<$<NOT:$<CXX_COMPILER_ID:MSVC>>:-O3>)
set_target_properties(_core PROPERTIES
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
safetrack_warnings(_core)

# scikit-build-core maps python/safetrack -> safetrack in the wheel.
install(TARGETS _core DESTINATION safetrack)
