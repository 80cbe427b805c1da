# --- flight-log CSV ---
servobench_add_test(estimation flight_log LIBS servobench::estimation)

# --- identification ---
servobench_add_test(estimation identification LIBS servobench::estimation)
# The motor-model stage: two time constants, the thrust curve (estimation/motor_fit.h).
servobench_add_test(estimation motor_fit LIBS servobench::estimation)
# The airborne intervals it fits (hand-made logs, and a simulated flight with time on the ground).
servobench_add_test(estimation flight_intervals LIBS servobench::estimation)

# --- PX4 ULog ---
# ulog_writer.h (a test-only ULog writer) lives beside the tests; the real PX4 logs are in tests/data/px4-ulog.
foreach(unit ulog ulog_export)
  servobench_add_test(estimation ${unit} LIBS servobench::estimation servobench_allocation_counter)
  target_include_directories(estimation_${unit}_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endforeach()
