# The Python client (client/python): its unit tests against an in-process
# fake server, the offline install, live tests against servobench-server on
# loopback, examples/python_ibvs.py flying paper_sim, and the bit-identity
# of the Python ibvs_pd law with the C++ one. Labelled `python`
# (`ctest -L python`); the names start with Python (`ctest -R Python`).
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(STATUS "python3 not found: the Python client tests are not registered")
  return()
endif()

set(python_client ${PROJECT_SOURCE_DIR}/client/python)

add_test(NAME PythonClientUnit
         COMMAND ${Python3_EXECUTABLE} -m unittest discover -s tests -t . -v
         WORKING_DIRECTORY ${python_client})
set_tests_properties(PythonClientUnit PROPERTIES LABELS python ENVIRONMENT "PYTHONPATH=${python_client}")

# pip install --no-build-isolation needs pip, setuptools and wheel: Debian's
# interpreter has them from tools/setup.sh (another python3 first in PATH,
# e.g. pyenv's, may lack wheel), so the check prefers it.
if(EXISTS /usr/bin/python3)
  set(SERVOBENCH_PIP_PYTHON /usr/bin/python3 CACHE FILEPATH "python3 with pip/setuptools/wheel for the install check")
else()
  set(SERVOBENCH_PIP_PYTHON ${Python3_EXECUTABLE} CACHE FILEPATH "python3 with pip/setuptools/wheel for the install check")
endif()
# The unit tests once more with that interpreter when it is another one:
# Debian's has python3-numpy (tools/setup.sh), so the numpy=True paths run
# there instead of being skipped.
if(NOT SERVOBENCH_PIP_PYTHON STREQUAL Python3_EXECUTABLE)
  add_test(NAME PythonClientUnitSystemPython
           COMMAND ${SERVOBENCH_PIP_PYTHON} -m unittest discover -s tests -t . -v
           WORKING_DIRECTORY ${python_client})
  set_tests_properties(PythonClientUnitSystemPython PROPERTIES LABELS python
                       ENVIRONMENT "PYTHONPATH=${python_client}")
endif()
add_test(NAME PythonClientInstall COMMAND ${SERVOBENCH_PIP_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/install_check.py)
set_tests_properties(PythonClientInstall PROPERTIES LABELS python)

if(TARGET servobench-server)
  # A tree whose server has the lockstep (server/lockstep) must run the
  # lockstep tests: a skip there would hide a broken server.
  set(lockstep_env "SERVOBENCH_REQUIRE_LOCKSTEP=0")
  if(TARGET servobench_lockstep)
    set(lockstep_env "SERVOBENCH_REQUIRE_LOCKSTEP=1")
  endif()
  add_test(NAME PythonClientLive
           COMMAND ${Python3_EXECUTABLE} -m unittest -v test_live
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(PythonClientLive PROPERTIES LABELS python_e2e TIMEOUT 900
                       ENVIRONMENT "SERVOBENCH_SERVER=$<TARGET_FILE:servobench-server>;${lockstep_env}")
  # paper_sim (80 s simulated) flown by the Python ibvs_pd through a server
  # this test starts; exit 0 only when the vehicle converged. Skipped (77)
  # when the server has no remote controllers.
  add_test(NAME PythonIbvsExample
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/with_server.py $<TARGET_FILE:servobench-server>
                   --skip-without-lockstep --
                   ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/python_ibvs.py --server 127.0.0.1:{port})
  set_tests_properties(PythonIbvsExample PROPERTIES LABELS python_e2e TIMEOUT 1200 SKIP_RETURN_CODE 77
                       ENVIRONMENT "${lockstep_env}")
endif()

# The Python ibvs_pd law against the C++ header, bit for bit.
set(ibvs_pd_law_dir ${PROJECT_SOURCE_DIR}/examples/plugin_ibvs_pd)
if(EXISTS ${ibvs_pd_law_dir}/ibvs_pd_law.h)
  add_executable(python_ibvs_pd_law_check ibvs_pd_law_check.cc)
  target_include_directories(python_ibvs_pd_law_check PRIVATE ${ibvs_pd_law_dir})
  # As the plugin is built: the law must round exactly as written.
  target_compile_options(python_ibvs_pd_law_check PRIVATE -ffp-contract=off)
  add_test(NAME PythonIbvsPdLaw COMMAND ${Python3_EXECUTABLE} -m unittest -v test_ibvs_pd_law
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(PythonIbvsPdLaw PROPERTIES LABELS python
                       ENVIRONMENT "IBVS_PD_LAW_CHECK=$<TARGET_FILE:python_ibvs_pd_law_check>")
endif()

# The same flight: paper_sim_ibvs_pd by the plugin in-process and by the
# Python law through the server, every deterministic metric equal.
if(TARGET servobench_ibvs_pd AND TARGET servobench-server AND TARGET servobench)
  add_test(NAME PythonIbvsMatchesPlugin COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_matches_plugin.py)
  set_tests_properties(PythonIbvsMatchesPlugin PROPERTIES LABELS python_e2e TIMEOUT 1200 SKIP_RETURN_CODE 77
                       ENVIRONMENT "SERVOBENCH_SERVER=$<TARGET_FILE:servobench-server>;SERVOBENCH_CLI=$<TARGET_FILE:servobench>;IBVS_PD_PLUGIN=$<TARGET_FILE:servobench_ibvs_pd>;${lockstep_env}")
endif()
