# --- flight-log CSV ---
servobench_add_test(estimation flight_log LIBS servobench::estimation)

# --- identification ---

# --- PX4 ULog ---
