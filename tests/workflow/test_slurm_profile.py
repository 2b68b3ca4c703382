"""The SLURM profile and the cluster check's files keep the settings that a one-node SLURM without
accounting needs (traps measured in docs/cluster.md#traps).

Cheap: nothing here submits a job. The real submission test is .ci/slurm_check.sh (run by .ci/run).
Uses Snakemake's own argument parser (snakemake.cli.get_argument_parser, Snakemake 9.27.1 pinned in
requirements.txt) so that a key Snakemake does not know fails here, as it would fail the run.
"""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SLURM_PROFILE = ROOT / "profiles" / "slurm"
DEFAULT_PROFILE = ROOT / "profiles" / "default"
CHECK = ROOT / ".ci" / "slurm_check.sh"
TEMPLATE = ROOT / ".ci" / "slurm" / "slurm.conf.in"


def load(profile_dir):
    cfg = yaml.safe_load((profile_dir / "config.yaml").read_text())
    assert isinstance(cfg, dict), f"{profile_dir}/config.yaml is not a mapping"
    return cfg


def parse(*profiles):
    """Settings as Snakemake derives them from these profiles (later ones win, like the workflow
    profile profiles/default over --profile profiles/slurm). Unknown keys exit with status 2."""
    from snakemake.cli import get_argument_parser

    return get_argument_parser(profiles=[str(p) for p in profiles]).parse_args([])


@pytest.fixture(scope="module")
def effective():
    """What `snakemake --profile profiles/slurm` uses: profiles/default is applied on top."""
    return parse(SLURM_PROFILE, DEFAULT_PROFILE)


def test_every_key_is_a_snakemake_option(tmp_path, capsys):
    parse(SLURM_PROFILE)  # raises SystemExit(2) on an unknown key
    bad = dict(load(SLURM_PROFILE), **{"slurm-status-comand": "squeue"})  # a typo must be caught
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(SystemExit) as exc:
        parse(tmp_path)
    assert exc.value.code == 2
    assert "slurm-status-comand" in capsys.readouterr().err


def test_executor_and_status_checks(effective):
    assert effective.executor == "slurm"
    # sacct without accounting never reports a failed job: Snakemake would wait forever
    assert effective.slurm_status_command == "squeue"
    # the default 40 s made a 7-job DAG take 203 s instead of ~50 s
    assert isinstance(effective.slurm_init_seconds_before_status_checks, int)
    assert 1 <= effective.slurm_init_seconds_before_status_checks <= 5


def test_account(effective):
    """Either no --account at all, or an explicit one: account guessing needs sacct."""
    resources = effective.default_resources or {}
    # an unset plugin option parses as dataclasses.MISSING (truthy), hence `is True`
    assert effective.slurm_no_account is True or "slurm_account" in resources


def test_job_caps_and_resources(effective):
    assert isinstance(effective.jobs, int) and effective.jobs >= 1
    # `cores` caps the CPUs a group job asks for; without it a group can ask for more than a node has
    assert isinstance(effective.cores, int) and 1 <= effective.cores
    assert isinstance(effective.retries, int) and 0 <= effective.retries <= 3
    resources = effective.default_resources
    assert "mem_mb" in resources and "runtime" in resources
    raw = load(SLURM_PROFILE)["default-resources"]
    assert int(raw["mem_mb"]) > 0 and int(raw["runtime"]) > 0


def test_default_profile_does_not_override_cluster_keys():
    """profiles/default is applied after --profile and wins: it must leave the cluster keys alone."""
    default = load(DEFAULT_PROFILE)
    clash = sorted(
        k for k in default if k in {"executor", "jobs", "default-resources", "retries"} or k.startswith("slurm-")
    )
    assert not clash, f"profiles/default/config.yaml sets cluster keys {clash}"


def test_plugin_accepts_the_values(effective):
    from snakemake_executor_plugin_slurm import ExecutorSettings

    ExecutorSettings(  # __post_init__ validates (WorkflowError on a bad value)
        status_command=effective.slurm_status_command,
        init_seconds_before_status_checks=effective.slurm_init_seconds_before_status_checks,
        no_account=effective.slurm_no_account,
    )


def template_settings():
    out = {}
    for line in TEMPLATE.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#") and "=" in line and not line.startswith(("NodeName", "PartitionName")):
            key, value = line.split("=", 1)
            out[key] = value
    return out


def test_slurm_conf_template(effective):
    conf = template_settings()
    init = effective.slurm_init_seconds_before_status_checks
    init = init if isinstance(init, int) else 40  # the plugin's default
    # squeue forgets finished jobs after MinJobAge; below 3x the first check interval the plugin
    # falls back to sacct, which hangs without accounting
    assert int(conf["MinJobAge"]) >= max(120, 3 * init)
    assert conf["AccountingStorageType"] == "accounting_storage/none"
    assert conf["ProctrackType"] == "proctrack/linuxproc" and conf["TaskPlugin"] == "task/none"  # no cgroups
    assert conf["SelectType"] == "select/cons_tres"
    assert conf["SlurmctldHost"] == "@HOST@(127.0.0.1)"
    text = TEMPLATE.read_text()
    assert text.splitlines()[0] == "# written by rdabs .ci/slurm_check.sh"  # the script's ownership marker
    for placeholder in ("@HOST@", "@DIR@", "@NODE_HW@", "@MEM_MB@"):
        assert placeholder in text
    assert re.search(r"^NodeName=@HOST@ NodeAddr=127\.0\.0\.1 @NODE_HW@ RealMemory=@MEM_MB@", text, re.M)
    for key in ("StateSaveLocation", "SlurmdSpoolDir", "SlurmctldPidFile", "SlurmdPidFile"):
        assert conf[key].startswith("@DIR@/"), key


def test_check_script_is_wired_and_parses():
    assert os.access(CHECK, os.X_OK), ".ci/run only calls .ci/slurm_check.sh when it is executable"
    subprocess.run(["bash", "-n", str(CHECK)], check=True)
    text = CHECK.read_text()
    assert "timeout -k 10" in text and "--profile" in text and "sha256sum" in text


def test_check_script_skips_without_root():
    """Without root it prints a SKIPPED line and exits 0 before touching anything."""
    if os.geteuid() == 0:
        if shutil.which("runuser") is None:
            pytest.skip("root without runuser: cannot drop privileges for this test")
        cmd = ["runuser", "-u", "nobody", "--", "bash", "-s"]  # script on stdin: the clone may be unreadable to nobody
    else:
        cmd = ["bash", "-s"]
    with open(CHECK) as script:
        proc = subprocess.run(cmd, stdin=script, capture_output=True, text=True, timeout=60, cwd="/")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"^SKIPPED: not root", proc.stdout, re.M), proc.stdout + proc.stderr
