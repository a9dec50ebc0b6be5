"""Errors a user can cause. The CLI prints each as one line, exits non-zero; a traceback is a bug."""

from __future__ import annotations


class RmmError(Exception):
    """Base of every error caused by input, configuration or environment (not by a bug)."""

    exit_code = 2

    def one_line(self) -> str:
        return str(self).replace("\n", " ")


class CdmError(RmmError):
    """A CDM that cannot be read: names the file, the place (line or XPath), keyword and reason."""

    def __init__(self, reason: str, *, file: str | None = None, line: int | None = None,
                 key: str | None = None, xpath: str | None = None):
        self.reason = reason
        self.file = file
        self.line = line
        self.key = key
        self.xpath = xpath
        super().__init__(self._format())

    def _format(self) -> str:
        place = self.file or "<input>"
        if self.line is not None:
            place += f":{self.line}"
        elif self.xpath:
            place += f":{self.xpath}"
        if self.key:
            return f"{place}: {self.key}: {self.reason}"
        return f"{place}: {self.reason}"

    def with_file(self, file: str) -> CdmError:
        """The same error, naming `file` (readers raise before they know the file name)."""
        return CdmError(self.reason, file=file, line=self.line, key=self.key, xpath=self.xpath)


class ConfigError(RmmError):
    """A configuration file or value that is wrong: names the file and the key."""


class GeometryError(RmmError):
    """An encounter whose geometry does not allow the asked computation (e.g. zero relative velocity)."""


class CovarianceError(RmmError):
    """A covariance that cannot be used (negative variances, a 'DEFAULT' covariance, missing)."""


class DeliveryError(RmmError):
    """A report that was written but could not be delivered (SMTP down, refused, bad login)."""

    exit_code = 3
