"""The HDF5 signal store: one file per dataset, written by the generator and the importers.

Layout (see ``docs/store.md``)::

    /signals       float32 [N, channels, samples], chunked along N
    /label         int64   [N]   class index into attrs["class_names"]
    /fault         str     [N]   fault name (e.g. "healthy", "broken")
    /severity      str     [N]   JSON object of the fault's severity parameters (SI units)
    /run_id        int64   [N]   realisation (simulated run or recording block); splits group on it
    /unit_id       int64   [N]   physical gear set (simulated: one pinion + gear with its own
                                 manufacturing deviations, used over several runs); -1 unknown
    /speed_rpm     float64 [N]
    /load_nm       float64 [N]
    /load_pct      float64 [N]   load in percent of a rig's range (recordings), NaN where unknown
    /start_sample  int64   [N]   first sample of the segment within its run/recording
    /source        str     [N]   where the segment came from (run tag or recording file name)
    /tacho_s       float64 [N][] optional (RAGGED_FIELDS): tachometer pulse times (s from the
                                 segment's first sample) of the monitored shaft, the pulses in the
                                 segment and the nearest one on either side; /tacho_gear_s the
                                 gear shaft's (simulated stores); attrs tacho_pulses_per_rev, ...
    attrs: fs_hz, class_names (JSON), channel_names (JSON), segment_samples, gearnet_version,
           seed, config_yaml (the fully resolved generator/import config), kind ("simulated"/"recorded")

Writing is atomic (:mod:`gearnet.utils.atomic`): :class:`SignalStoreWriter` writes
``<path>.tmp-<pid>`` and commits it to the final name only when closed without error (created
exclusively unless ``overwrite``: of two writers of one new store, one wins), so an interrupted
or failed write (Ctrl-C included) never leaves a partial file under the final name.
:class:`SignalStore` opens the file lazily and reopens it in each process, so it is safe to hand
to DataLoader worker processes.

Integrity: every numeric dataset is written with HDF5's Fletcher-32 checksum filter (a damaged
chunk fails to read), and the attribute ``content_sha256`` holds the SHA-256 of each dataset's
content as written (JSON ``{dataset: hex}``).  The variable-length string columns cannot carry
an HDF5 filter ("not suitable for filters"); they, and a chunk zeroed together with its own
checksum (Fletcher-32 of zeros is zero), are caught by the content hash.  The reader checks the
metadata hashes on every open and the ``signals`` hash on open up to :data:`VERIFY_ON_OPEN_BYTES`
(above it, on request: ``SignalStore(path, verify=True)`` or :meth:`SignalStore.verify`).
The attributes are covered too: ``attrs_sha256`` holds the SHA-256 of every other attribute
(JSON ``{attribute: hex}``), checked on every open, so an edited ``fs_hz``, ``class_names`` or
``segment_samples`` is refused naming the attribute.  On open the attributes are also checked
against the data (:meth:`SignalStore._check_consistency`): one class name per label, one channel
name per channel, ``segment_samples`` equal to the segment length, every column as long as
``signals``.  Stores written before these checks existed have no ``content_sha256`` (or no
``attrs_sha256``) and are read without that hash.

A full disk (or a file-size limit) while writing gives one line naming the store: the writer
checks the free space before each block (:func:`gearnet.utils.atomic.check_free_space`), and if
HDF5 still fails, the temporary file is discarded without letting HDF5 flush into the full disk
(its descriptor is pointed at ``/dev/null`` first; a plain close crashed the interpreter).
"""


from gearnet.store.format import (
    ATTRS_HASH_ATTR,
    HASH_ATTR,
    META_FIELDS,
    RAGGED_FIELDS,
    REQUIRED_ATTRS,
    VERIFY_ON_OPEN_BYTES,
    StoreError,
)
from gearnet.store.reader import SignalStore, store_is_built
from gearnet.store.writer import SignalStoreWriter

__all__ = [
    "store_is_built",
    "ATTRS_HASH_ATTR",
    "HASH_ATTR",
    "META_FIELDS",
    "RAGGED_FIELDS",
    "REQUIRED_ATTRS",
    "VERIFY_ON_OPEN_BYTES",
    "SignalStore",
    "SignalStoreWriter",
    "StoreError",
]
