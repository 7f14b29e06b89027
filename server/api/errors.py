"""The API's own handler of request validation errors: FastAPI's 422 body, for any bytes a client sends.

FastAPI's default handler echoes the refused input, and fails with a 500 (UnicodeDecodeError) when that input
is a body of bytes that are not UTF-8 (sent without a JSON content type). Here bytes are echoed with
replacement characters: the same 422 body, never a server error.
"""

from __future__ import annotations

from fastapi import FastAPI, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse


async def request_validation_error(request: Request, exc: Exception) -> JSONResponse:
    errors = exc.errors() if isinstance(exc, RequestValidationError) else [{"msg": str(exc)}]
    detail = jsonable_encoder(errors, custom_encoder={bytes: lambda b: b.decode("utf-8", "replace")})
    return JSONResponse(status_code=status.HTTP_422_UNPROCESSABLE_CONTENT, content={"detail": detail})


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(RequestValidationError, request_validation_error)
