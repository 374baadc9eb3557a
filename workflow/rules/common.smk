# Helpers shared by the Snakefile and the rule files (included first by the Snakefile).
import warnings

from snakemake.logging import logger

# Loading a grid warns about what is allowed but doubtful (a soft contact for a large
# mass ratio, SoftContactWarning). Snakemake parses the Snakefile again in every process it
# starts for jobs (each SLURM job, and the job step inside it), where the same warnings
# would be repeated in every job's log. The loaders therefore run through
# warned_once: the process the user started shows each warning once, as one line
# without Python's echo of the source line; the job processes show none.
_SHOWN_WARNINGS = set()


def warned_once(load, *args, **kwargs):
    """``load(*args, **kwargs)``, showing the warnings it raises once per workflow."""
    caught = []
    try:
        # The filters in force decide what is recorded (ignored categories stay ignored);
        # catch_warnings forgets what this process has shown before.
        with warnings.catch_warnings(record=True) as caught:
            return load(*args, **kwargs)
    finally:
        if workflow.is_main_process:
            for w in caught:
                text = f"{w.category.__name__}: {w.message}"
                if text not in _SHOWN_WARNINGS:
                    _SHOWN_WARNINGS.add(text)
                    logger.warning(text)
