# safetrack-bridge (the LCM bridge) and the LCM message types generated from lcm_types/*.lcm:
#   C++ headers <safetrack_msgs/<type>.hpp> (LCM package safetrack_msgs, so that another team's
#   lcm-gen output never shadows the Python package safetrack), and the Python package
#   safetrack.lcmtypes. Both, with the .lcm files, are installed by the wheel and by
#   `cmake --install` (see the end of this file); a jar for lcm-spy is built when a JDK is found.
#
# Needs the PyPI wheel lcm (headers, liblcm, lcm-gen and a CMake config under site-packages;
# found through ${Python_EXECUTABLE}) and toml++ (Debian: libtomlplusplus-dev; used header-only).

# ------------------------------------------------------------------------------------ lcm ---
if(NOT Python_EXECUTABLE)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter)
endif()
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import lcm, os; print(os.path.dirname(os.path.dirname(lcm.__file__)))"
  OUTPUT_VARIABLE SAFETRACK_LCM_SITE
  RESULT_VARIABLE _safetrack_lcm_rc
  ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
if(_safetrack_lcm_rc EQUAL 0 AND SAFETRACK_LCM_SITE)
  list(APPEND CMAKE_PREFIX_PATH "${SAFETRACK_LCM_SITE}")
endif()
find_package(lcm CONFIG)
if(NOT lcm_FOUND OR NOT TARGET lcm OR NOT TARGET lcm-gen)
  message(FATAL_ERROR
    "safetrack: SAFETRACK_BUILD_BRIDGE=ON needs LCM: install the lcm wheel into the Python used "
    "for the build (${Python_EXECUTABLE}): `${Python_EXECUTABLE} -m pip install lcm==1.5.3`, or "
    "point lcm_DIR at a directory with lcmConfig.cmake.")
endif()
message(STATUS "safetrack: LCM ${lcm_VERSION} from ${lcm_DIR}")

get_target_property(_safetrack_liblcm lcm IMPORTED_LOCATION_RELEASE)
if(NOT _safetrack_liblcm)
  get_target_property(_safetrack_liblcm lcm LOCATION)
endif()
get_filename_component(SAFETRACK_LCM_LIBDIR "${_safetrack_liblcm}" DIRECTORY)

# toml++: target safetrack_tomlplusplus (cmake/tomlplusplus.cmake, included by the top level).

# ------------------------------------------------------------------------ generated types ---
file(GLOB SAFETRACK_LCM_FILES CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/lcm_types/*.lcm")
if(NOT SAFETRACK_LCM_FILES)
  message(FATAL_ERROR "safetrack: no lcm_types/*.lcm files")
endif()
list(SORT SAFETRACK_LCM_FILES)
set(SAFETRACK_LCMGEN_DIR "${CMAKE_CURRENT_BINARY_DIR}/lcmgen")
set(_cpp_out "")
set(_py_out "")
set(SAFETRACK_LCM_TYPES "")
foreach(f IN LISTS SAFETRACK_LCM_FILES)
  file(STRINGS "${f}" _pkg REGEX "^[ \t]*package[ \t]+[A-Za-z0-9_.]+[ \t]*;")
  string(REGEX REPLACE "^[ \t]*package[ \t]+([A-Za-z0-9_.]+).*" "\\1" _pkg "${_pkg}")
  if(NOT _pkg STREQUAL "safetrack_msgs")
    message(FATAL_ERROR "safetrack: ${f}: package must be `safetrack_msgs`, is `${_pkg}`")
  endif()
  file(STRINGS "${f}" _structs REGEX "^[ \t]*struct[ \t]+[A-Za-z0-9_]+")
  foreach(s IN LISTS _structs)
    string(REGEX REPLACE "^[ \t]*struct[ \t]+([A-Za-z0-9_]+).*" "\\1" _name "${s}")
    list(APPEND SAFETRACK_LCM_TYPES "${_name}")
    list(APPEND _cpp_out "${SAFETRACK_LCMGEN_DIR}/cpp/safetrack_msgs/${_name}.hpp")
    list(APPEND _py_out "${SAFETRACK_LCMGEN_DIR}/python/safetrack/_lcm/safetrack_msgs/${_name}.py")
  endforeach()
endforeach()
list(APPEND _py_out "${SAFETRACK_LCMGEN_DIR}/python/safetrack/_lcm/safetrack_msgs/__init__.py"
                    "${SAFETRACK_LCMGEN_DIR}/python/safetrack/_lcm/__init__.py")

add_custom_command(
  OUTPUT ${_cpp_out}
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${SAFETRACK_LCMGEN_DIR}/cpp"
  COMMAND lcm-gen --cpp --cpp-std c++11 --cpp-hpath "${SAFETRACK_LCMGEN_DIR}/cpp" ${SAFETRACK_LCM_FILES}
  DEPENDS ${SAFETRACK_LCM_FILES}
  COMMENT "lcm-gen: C++ types of lcm_types/*.lcm"
  VERBATIM)
# lcm-gen's Python modules import their package absolutely (`import safetrack._lcm.safetrack_msgs`),
# so they are generated under that prefix; safetrack/lcmtypes re-exports them.
add_custom_command(
  OUTPUT ${_py_out}
  COMMAND "${CMAKE_COMMAND}" -E rm -rf "${SAFETRACK_LCMGEN_DIR}/python/safetrack/_lcm"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${SAFETRACK_LCMGEN_DIR}/python"
  COMMAND lcm-gen --python --ppath "${SAFETRACK_LCMGEN_DIR}/python" --package-prefix safetrack._lcm
          ${SAFETRACK_LCM_FILES}
  DEPENDS ${SAFETRACK_LCM_FILES}
  COMMENT "lcm-gen: Python types of lcm_types/*.lcm"
  VERBATIM)
set(SAFETRACK_LCM_PY_IMPORTS "")
set(SAFETRACK_LCM_PY_ALL "")
foreach(t IN LISTS SAFETRACK_LCM_TYPES)
  string(APPEND SAFETRACK_LCM_PY_IMPORTS "from safetrack._lcm.safetrack_msgs.${t} import ${t}\n")
  string(APPEND SAFETRACK_LCM_PY_ALL "\"${t}\", ")
endforeach()
configure_file(lcmtypes_init.py.in "${SAFETRACK_LCMGEN_DIR}/python/safetrack/lcmtypes/__init__.py" @ONLY)
add_custom_target(safetrack_lcmtypes ALL DEPENDS ${_cpp_out} ${_py_out})

add_library(safetrack_lcmtypes_cpp INTERFACE)
target_include_directories(safetrack_lcmtypes_cpp INTERFACE "${SAFETRACK_LCMGEN_DIR}/cpp")
target_link_libraries(safetrack_lcmtypes_cpp INTERFACE lcm-coretypes)
add_dependencies(safetrack_lcmtypes_cpp safetrack_lcmtypes)

# ------------------------------------------------------------------------------- targets ---
option(SAFETRACK_BRIDGE_ALLOC_COUNTER
       "Count heap allocations of the bridge's control thread (malloc interposition; glibc)" ON)

# Everything but main(): shared by the executable and tests/cpp/bridge.
add_library(safetrack_bridge_core STATIC bridge_config.cpp bridge_core.cpp)
target_include_directories(safetrack_bridge_core PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(safetrack_bridge_core
  PUBLIC safetrack::safetrack safetrack_lcmtypes_cpp
  PUBLIC safetrack_tomlplusplus)
target_compile_features(safetrack_bridge_core PUBLIC cxx_std_17)
safetrack_warnings(safetrack_bridge_core)

# The allocation counter must be linked into each executable (it interposes malloc there).
add_library(safetrack_bridge_alloc OBJECT alloc_counter.cpp)
target_include_directories(safetrack_bridge_alloc PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
if(NOT SAFETRACK_BRIDGE_ALLOC_COUNTER)
  target_compile_definitions(safetrack_bridge_alloc PRIVATE SAFETRACK_BRIDGE_NO_ALLOC_COUNTER)
endif()
safetrack_warnings(safetrack_bridge_alloc)

add_executable(safetrack-bridge bridge_main.cpp $<TARGET_OBJECTS:safetrack_bridge_alloc>)
target_link_libraries(safetrack-bridge PRIVATE safetrack_bridge_core lcm)
safetrack_warnings(safetrack-bridge)

# Run-time search path for liblcm.so: the installed lcm wheel's site-packages/lib, relative to
# the directory the executable is installed in (the environment's scripts directory), then the
# lcm found at build time (absolute; useless after a build-isolated pip install, harmless).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import os, sysconfig; print(os.path.relpath(sysconfig.get_path('platlib'), sysconfig.get_path('scripts')).replace(os.sep, '/'))"
  OUTPUT_VARIABLE _safetrack_rel_platlib
  RESULT_VARIABLE _safetrack_rel_rc
  ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import sys; print(f'python{sys.version_info[0]}.{sys.version_info[1]}')"
  OUTPUT_VARIABLE _safetrack_pyver ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
# --config NAME finds the shipped scenarios (bridge_main.cpp, resolve_config).
if(_safetrack_rel_rc EQUAL 0 AND _safetrack_rel_platlib)
  target_compile_definitions(safetrack-bridge PRIVATE
    SAFETRACK_REL_PLATLIB="${_safetrack_rel_platlib}")
endif()
if(NOT DEFINED SKBUILD)
  target_compile_definitions(safetrack-bridge PRIVATE
    SAFETRACK_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/python/safetrack/data")
endif()
set(_safetrack_rpath "")
if(_safetrack_rel_rc EQUAL 0 AND _safetrack_rel_platlib)
  list(APPEND _safetrack_rpath "$ORIGIN/${_safetrack_rel_platlib}/lib")
endif()
if(_safetrack_pyver)
  list(APPEND _safetrack_rpath "$ORIGIN/../lib/${_safetrack_pyver}/site-packages/lib")
endif()
# The build-time LCM directory only outside a wheel build: in an isolated pip build it is a
# temporary directory that is gone after the install (the $ORIGIN entries find the runtime lcm).
if(NOT DEFINED SKBUILD)
  list(APPEND _safetrack_rpath "${SAFETRACK_LCM_LIBDIR}")
endif()
list(REMOVE_DUPLICATES _safetrack_rpath)
set_target_properties(safetrack-bridge PROPERTIES INSTALL_RPATH "${_safetrack_rpath}")
message(STATUS "safetrack: safetrack-bridge install RPATH: ${_safetrack_rpath}")

# ------------------------------------------------------------------------ jar for lcm-spy ---
# Built when a JDK is found and the lcm wheel ships lcm.jar: lcm-spy then decodes the messages
# (`lcm-spy --lcm-url ... -cp safetrack_msgs.jar` or CLASSPATH).
set(SAFETRACK_LCM_JAR "")
find_package(Java COMPONENTS Development QUIET)
set(_safetrack_lcm_jar_dep "${SAFETRACK_LCM_SITE}/share/java/lcm.jar")
if(Java_JAVAC_EXECUTABLE AND Java_JAR_EXECUTABLE AND EXISTS "${_safetrack_lcm_jar_dep}")
  set(_java "${SAFETRACK_LCMGEN_DIR}/java")
  set(SAFETRACK_LCM_JAR "${SAFETRACK_LCMGEN_DIR}/safetrack_msgs.jar")
  set(_java_src "")
  foreach(t IN LISTS SAFETRACK_LCM_TYPES)
    list(APPEND _java_src "${_java}/src/safetrack_msgs/${t}.java")
  endforeach()
  add_custom_command(
    OUTPUT "${SAFETRACK_LCM_JAR}"
    COMMAND "${CMAKE_COMMAND}" -E rm -rf "${_java}"
    COMMAND "${CMAKE_COMMAND}" -E make_directory "${_java}/src" "${_java}/classes"
    COMMAND lcm-gen --java --jpath "${_java}/src" ${SAFETRACK_LCM_FILES}
    COMMAND "${Java_JAVAC_EXECUTABLE}" -nowarn -cp "${_safetrack_lcm_jar_dep}"
            -d "${_java}/classes" ${_java_src}
    COMMAND "${Java_JAR_EXECUTABLE}" cf "${SAFETRACK_LCM_JAR}" -C "${_java}/classes" .
    DEPENDS ${SAFETRACK_LCM_FILES}
    COMMENT "lcm-gen --java + javac: ${SAFETRACK_LCM_JAR} (for lcm-spy)"
    VERBATIM)
  add_custom_target(safetrack_lcm_jar ALL DEPENDS "${SAFETRACK_LCM_JAR}")
  message(STATUS "safetrack: building safetrack_msgs.jar for lcm-spy (${Java_JAVAC_EXECUTABLE})")
else()
  message(STATUS "safetrack: no JDK (javac, jar) or no lcm.jar: safetrack_msgs.jar not built")
endif()

# ------------------------------------------------------------------------------- install ---
# The message types for other teams: the .lcm files, the generated C++ headers
# <safetrack_msgs/TYPE.hpp> and, with a JDK, the jar.
if(DEFINED SKBUILD)
  # On PATH after `pip install .`; the Python types go into the wheel's safetrack package, the
  # .lcm files and the jar into safetrack/lcm_types, the headers into safetrack/include
  # (safetrack.lcmtypes.LCM_DIR, INCLUDE_DIR, JAR).
  install(TARGETS safetrack-bridge DESTINATION "${SKBUILD_SCRIPTS_DIR}")
  install(DIRECTORY "${SAFETRACK_LCMGEN_DIR}/python/safetrack/_lcm" DESTINATION safetrack
          FILES_MATCHING PATTERN "*.py")
  install(FILES "${SAFETRACK_LCMGEN_DIR}/python/safetrack/lcmtypes/__init__.py"
          DESTINATION safetrack/lcmtypes)
  install(FILES ${SAFETRACK_LCM_FILES} ${SAFETRACK_LCM_JAR} DESTINATION safetrack/lcm_types)
  install(DIRECTORY "${SAFETRACK_LCMGEN_DIR}/cpp/safetrack_msgs" DESTINATION safetrack/include
          FILES_MATCHING PATTERN "*.hpp")
else()
  install(TARGETS safetrack-bridge RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
  install(FILES ${SAFETRACK_LCM_FILES} DESTINATION "${CMAKE_INSTALL_DATADIR}/safetrack/lcm_types")
  install(DIRECTORY "${SAFETRACK_LCMGEN_DIR}/cpp/safetrack_msgs"
          DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}" FILES_MATCHING PATTERN "*.hpp")
  if(SAFETRACK_LCM_JAR)
    install(FILES "${SAFETRACK_LCM_JAR}" DESTINATION "${CMAKE_INSTALL_DATADIR}/java")
  endif()
endif()

# ---------------------------------------------------------------------------------- fuzzing ---
# libFuzzer harnesses of the bridge and the controller (clang only; `bash .ci/dev.sh fuzz`).
option(SAFETRACK_BUILD_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang)" OFF)
if(SAFETRACK_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "safetrack: SAFETRACK_BUILD_FUZZ=ON needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_subdirectory("${PROJECT_SOURCE_DIR}/tests/fuzz" "${CMAKE_BINARY_DIR}/tests/fuzz")
endif()
