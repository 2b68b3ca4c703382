# Local default profile (Snakemake picks up profiles/default automatically).
cores: 2
printshellcmds: false
rerun-incomplete: true
keep-going: false
latency-wait: 5
