# runpredict job service: `runpredict serve` on 0.0.0.0:8000, SQLite database on the /data volume.
#   docker build -t runpredict . && docker run -p 8000:8000 -v runpredict-data:/data runpredict
FROM python:3.11-slim
# gcc: the node derivatives are compiled once per model into RUNPREDICT_CACHE_DIR (solver/compiled.py)
RUN apt-get update && apt-get install -y --no-install-recommends gcc libc6-dev && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY solver solver
COPY runpredict runpredict
COPY service service
COPY web web
COPY migrations migrations
RUN pip install --no-cache-dir . && useradd --create-home --uid 1000 runpredict \
    && mkdir /data && chown runpredict /data
USER runpredict
ENV RUNPREDICT_HOST=0.0.0.0 RUNPREDICT_DATA_DIR=/data RUNPREDICT_CACHE_DIR=/data/cache
VOLUME /data
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz')"
CMD ["runpredict", "serve"]
