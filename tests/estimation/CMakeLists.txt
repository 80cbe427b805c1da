# --- flight-log CSV ---
servobench_add_test(estimation flight_log LIBS servobench::estimation)

# --- identification ---
servobench_add_test(estimation identification LIBS servobench::estimation)

# --- PX4 ULog ---
