"""A tuning study's storage follows the output rules: new or already Optuna's, never through a
link, a regular file, not in memory; a password never reaches a message."""

from __future__ import annotations

import os

import pytest

from fosc_mj.errors import ConfigError
from fosc_mj.experiments.tune.storage import open_storage, redacted, shown_storage
from tests.support import fosc

NOMINAL_ONLY = ("--training", "0")  # tune the nominal cases alone: a trial in a fraction of the time
TUNE = ("tune", "pid", *NOMINAL_ONLY, "--trials", "1", "--duration-s", "0.1", "--stiction", "soft", "--quiet")


def _refused(tmp_path, storage: str) -> str:
    done = fosc(*TUNE, "--storage", storage, cwd=tmp_path)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    return done.stderr


def test_a_file_that_is_not_optunas_is_refused_before_it_is_touched(tmp_path):
    notes, fake = tmp_path / "notes.txt", tmp_path / "fake.db"
    notes.write_text("my notes\n")
    fake.write_text("my notes\n")
    assert "holds something else than an Optuna journal" in _refused(tmp_path, "journal:notes.txt")
    assert "holds something else than an Optuna SQLite database" in _refused(tmp_path, "sqlite:///fake.db")
    assert notes.read_text() == fake.read_text() == "my notes\n"


def test_a_storage_reached_through_a_link_is_refused_and_its_target_never_created(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    os.symlink(outside / "x.db", work / "fosc-mj-tune.db")  # the default storage's name
    os.symlink(outside / "j.log", work / "link.log")
    assert "is a symbolic link" in _refused(work, "sqlite:///fosc-mj-tune.db")
    assert "is a symbolic link" in _refused(work, "journal:link.log")
    assert list(outside.iterdir()) == []


@pytest.mark.parametrize(
    ("storage", "words"),
    [
        ("journal:/dev/null", "is not a regular file"),
        ("sqlite:///:memory:", "keeps the study in memory"),
        ("sqlite://", "keeps the study in memory"),
    ],
)
def test_special_files_and_memory_are_refused(storage, words):
    with pytest.raises(ConfigError, match=words):
        open_storage(storage)


def test_a_new_or_optunas_own_file_opens_and_resumes(tmp_path):
    for storage in ("journal:j.log", "sqlite:///s.db"):
        first = fosc(*TUNE, "--storage", storage, cwd=tmp_path)
        assert first.returncode == 0, first.stderr
        again = fosc(*TUNE, "--storage", storage, "--resume", cwd=tmp_path)
        assert again.returncode == 0, again.stderr


def test_a_password_never_reaches_a_message():
    url = "postgresql://bob:s3cret@127.0.0.1:1/db"
    with pytest.raises(ConfigError) as refused:
        open_storage(url)
    assert "s3cret" not in str(refused.value) and "bob:***@127.0.0.1" in str(refused.value)
    assert shown_storage("sqlite:///:memory:") == "sqlite:///:memory:"  # nothing to hide: as typed


@pytest.mark.parametrize(
    "url, shown",
    [
        ("postgresql://bob:s3cret@h:5432/db", "postgresql://bob:***@h:5432/db"),
        ("postgresql://bob:s3c@ret@h/db", "postgresql://bob:***@h/db"),  # an @ in the password
        ("postgresql+psycopg://fosc@127.0.0.1:1/optuna?password=s3cret", "postgresql+psycopg://fosc@127.0.0.1:1/optuna?password=***"),
        ("postgresql:///db?host=/tmp&PassWord=s3cret&port=5", "postgresql:///db?host=/tmp&PassWord=***&port=5"),
        ("postgresql://h/db?passfile=/home/me/s3cret.pgpass", "postgresql://h/db?passfile=***"),
        ("postgresql://h/db?sslmode=require&sslpassword=s3cret&sslkey=/k/s3cret.key", "postgresql://h/db?sslmode=require&sslpassword=***&sslkey=***"),
        ("mysql+pymysql://u@h/db?passwd=s3cret#x", "mysql+pymysql://u@h/db?passwd=***#x"),
        ("postgresql://h/db?password=s3c;ret", "postgresql://h/db?password=***"),  # ; is not a separator
        ("postgresql://h/db?pass%77ord=s3cret", "postgresql://h/db?pass%77ord=***"),  # an encoded name
        ("postgresql://h/db?application_name=s3cret", "postgresql://h/db?application_name=s3cret"),  # not a secret
        ("sqlite:///:memory:", "sqlite:///:memory:"),
        ("journal:s3cret.log", "journal:s3cret.log"),  # a file name, no credential
    ],
)
def test_every_credential_of_a_url_is_hidden_and_nothing_else(url, shown):
    assert shown_storage(url) == shown


def test_a_drivers_message_loses_the_credentials_as_typed_and_as_decoded():
    url = "postgresql://bob:p%40ss@h/db?password=s3cr%26t"
    said = f"connection to {url} failed for bob with p@ss (password s3cr&t)"
    hidden = "connection to postgresql://bob:***@h/db?password=*** failed for bob with *** (password ***)"
    assert redacted(said, url) == hidden


def test_a_refused_storage_with_a_query_password_never_prints_it(tmp_path):
    stderr = _refused(tmp_path, "postgresql://127.0.0.1:1/db?password=s3cret&connect_timeout=1")
    assert "s3cret" not in stderr and "password=***" in stderr
