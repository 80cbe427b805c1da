# --- flight-log CSV ---

# --- identification ---
servobench_add_test(estimation identification LIBS servobench::estimation)

# --- PX4 ULog ---
