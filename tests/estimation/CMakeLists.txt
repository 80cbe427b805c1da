# --- flight-log CSV ---

# --- identification ---

# --- PX4 ULog ---
