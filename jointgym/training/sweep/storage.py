"""Optuna storages for ``jointgym sweep``: opening one (one-line errors), claiming a waiting trial
atomically, keeping a trial's heartbeat."""

from __future__ import annotations

import contextlib
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from jointgym.argparsing import cut

#: a stale trial is re-queued this many times
MAX_RETRY = 1
#: heartbeats a trial may miss before it counts as stale
GRACE_BEATS = 3
#: re-queues a failed trial (once) with its params and user attributes (the finished seeds' J)
with warnings.catch_warnings():  # Optuna marks the callback experimental; say it once, not per call
    warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
    RETRY = RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRY, inherit_intermediate_values=True)


class SweepError(ValueError):
    """A sweep problem reported as one line (storage, study, definition)."""


def safe_url(url: str) -> str:
    """``url`` with any password hidden, for messages."""
    if url.startswith("sqlite"):  # no password; SQLAlchemy would quote the path
        return cut(url, 120)
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 - an unparsable URL is shown as given
        return url


def sqlite_url(folder: Path) -> str:
    return f"sqlite:///{(folder / 'study.db').resolve()}"


def _serialise_sqlite(storage: RDBStorage) -> None:
    """Run every SQLite transaction as ``BEGIN IMMEDIATE`` (SQLAlchemy's pysqlite recipe).

    pysqlite runs a SELECT outside any transaction, so two processes could both read a trial as
    waiting and both claim it; SQLite has no row locks (``SELECT ... FOR UPDATE``, which makes
    Optuna's claim atomic on PostgreSQL and MySQL), but a write lock taken at the start of each
    transaction makes the read and the state change one step.
    """
    from sqlalchemy import event

    @event.listens_for(storage.engine, "connect")
    def _connect(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None  # no implicit BEGIN from pysqlite

    @event.listens_for(storage.engine, "begin")
    def _begin(connection: Any) -> None:
        connection.exec_driver_sql("BEGIN IMMEDIATE")

    storage.engine.dispose()  # connections made before the listeners are dropped


def _sqlite_file(url: str) -> Path | None:
    """The database file of a ``sqlite:///PATH`` URL (None for another database); ``SweepError``
    for an in-memory one, which the command's end (and every worker process) would lose."""
    if not url.startswith("sqlite"):
        return None
    from sqlalchemy.engine import make_url

    try:
        database = make_url(url).database
    except Exception as error:  # noqa: BLE001 - SQLAlchemy's ArgumentError and ValueError
        raise SweepError(f"--storage {cut(url, 80)}: not a database URL ({error})") from None
    if not database or database == ":memory:" or database.startswith("file::memory:"):
        raise SweepError(f"--storage {safe_url(url)}: an in-memory SQLite database ends with the command "
                         "and is not shared by workers; give a file, sqlite:///PATH")
    return Path(database)


#: the table every Optuna RDB storage holds (its schema version)
OPTUNA_TABLE = "version_info"


def _check_foreign_tables(url: str) -> None:
    """``SweepError`` when the database at ``url`` holds tables but not Optuna's: opening it as a
    storage would add Optuna's tables beside the user's before failing."""
    import sqlalchemy

    try:
        engine = sqlalchemy.create_engine(url)
    except Exception:  # noqa: BLE001 - an unusable URL is reported by open_storage
        return
    try:
        tables = sqlalchemy.inspect(engine).get_table_names()
    except Exception:  # noqa: BLE001 - unreachable: open_storage says so
        return
    finally:
        engine.dispose()
    if tables and OPTUNA_TABLE not in tables:
        shown = ", ".join(sorted(tables)[:3]) + (", ..." if len(tables) > 3 else "")
        raise SweepError(f"--storage {safe_url(url)}: holds tables that are not Optuna's ({shown}); "
                         "give a database of Optuna's or a new one")


def open_storage(url: str, heartbeat: int | None = None, must_exist: bool = False) -> RDBStorage:
    """Connect to (and if new, initialise) the storage at ``url``; one-line ``SweepError``, also
    for a database whose tables are not Optuna's. ``must_exist``: refuse a SQLite file that is
    not there (a report reads a study; it creates no database)."""
    import sqlalchemy.exc

    database = _sqlite_file(url)
    if must_exist and database is not None and not database.is_file():
        raise SweepError(f"--storage {safe_url(url)}: no such database file")
    _check_foreign_tables(url)
    kwargs: dict[str, Any] = {}
    if heartbeat is not None:
        kwargs = {"heartbeat_interval": heartbeat, "grace_period": GRACE_BEATS * heartbeat,
                  "heartbeat_stale_trial_callback": RETRY}
    engine_kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    for attempt in range(3):
        try:
            storage = RDBStorage(url, engine_kwargs=engine_kwargs, **kwargs)
            if url.startswith("sqlite"):
                _serialise_sqlite(storage)
            return storage
        except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError) as error:
            # workers starting at once on a new database race to create Optuna's tables
            failure = error
            time.sleep(0.5 + attempt)
        except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError, ImportError,
                ValueError) as error:
            failure = error
            break
    reason = str(getattr(failure, "orig", None) or failure).strip().splitlines()
    reason = reason[0] if reason else str(failure)
    if isinstance(failure, optuna.exceptions.StorageInternalError):
        cause = failure.__cause__ or failure.__context__
        reason = str(getattr(cause, "orig", None) or cause or failure).strip().splitlines()[0]
        reason = f"not an Optuna database, or one it cannot write ({reason})"
    raise SweepError(f"--storage {safe_url(url)}: cannot open ({cut(reason, 200)})")


@contextlib.contextmanager
def storage_errors(url: str) -> Iterator[None]:
    """Turn a database error while a study is read or written into a one-line ``SweepError``."""
    import sqlalchemy.exc

    try:
        yield
    except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError) as error:
        cause = error.__cause__ or error
        reason = str(getattr(cause, "orig", None) or cause).strip().splitlines()
        reason_text = reason[0] if reason else type(error).__name__
        if isinstance(cause, sqlalchemy.exc.OperationalError | sqlalchemy.exc.ProgrammingError):
            reason_text += "; are its tables Optuna's?"
        raise SweepError(f"--storage {safe_url(url)}: {cut(reason_text, 200)}") from None


def claim(study: optuna.Study) -> int | None:
    """The id of a waiting trial this worker now owns (the storage's compare-and-set on its state,
    as ``optuna.Study.ask`` pops its queue), or None if none is waiting."""
    for trial in study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
        try:
            if study._storage.set_trial_state_values(trial._trial_id, state=TrialState.RUNNING):
                # its first beat at once: a worker that dies before its heartbeat thread starts
                # leaves a trial that goes stale (and is re-queued), not one that runs forever
                study._storage.record_heartbeat(trial._trial_id)
                return trial._trial_id
        except optuna.exceptions.UpdateFinishedTrialError:
            continue
    return None


@contextlib.contextmanager
def heartbeat(storage: RDBStorage, trial_id: int, interval: int) -> Iterator[None]:
    stop = threading.Event()

    def beat() -> None:
        while True:
            storage.record_heartbeat(trial_id)
            if stop.wait(interval):
                return

    thread = threading.Thread(target=beat, name="optuna-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
