# Shipped models (issue 6).
