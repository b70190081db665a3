# Postgres 15 from Debian's own package, for a site whose Docker cannot pull postgres:15: the same
# environment (POSTGRES_USER, POSTGRES_PASSWORD, POSTGRES_DB) and data directory as the official image.
ARG BASE=hopper-postgres-base:bookworm
FROM ${BASE}
COPY entrypoint.sh /usr/local/bin/hopper-postgres-entrypoint
RUN chmod 755 /usr/local/bin/hopper-postgres-entrypoint \
 && mkdir -p /var/lib/postgresql/data /var/run/postgresql \
 && chown -R postgres:postgres /var/lib/postgresql /var/run/postgresql
ENV PATH=/usr/lib/postgresql/15/bin:$PATH PGDATA=/var/lib/postgresql/data
USER postgres
EXPOSE 5432
ENTRYPOINT ["hopper-postgres-entrypoint"]
