"""Controllers: the law protocol, frozen SMC/FSMC/AFSMC/ASMC/PID/CTC, the fuzzy engine and rule
tables, references, the registry's defaults and their sizing, gains files."""
