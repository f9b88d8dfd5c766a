<?xml version="1.0" encoding="UTF-8"?>
<!-- Adapts the gBSD of a .fdp stream (facecast/codec/fdp/, docs/fdp-format.md) to a mesh
     level: keeps the level records and the mesh blocks of levels 0..MESH_LEVEL (markers
     "L<level>" and "L<level> M<mesh>") and the position blocks of level MESH_LEVEL only
     (marker "P<level> M<mesh>": a coarser level's own positions are of no use to a face cut
     finer), and rewrites the header Parameter n_levels. Everything
     else (header, definitions) is copied. MESH_LEVEL (a string holding a number, default
     255: every level, the stream unchanged) is the finest level kept. Reads both the 2004 and the 2003 draft gBSD
     namespaces and writes what it reads. -->
<xsl:stylesheet version="1.0" xmlns:xsl="http://www.w3.org/1999/XSL/Transform"
                xmlns:gbsd="urn:mpeg:mpeg21:2003:01-DIA-gBSD-NS"
                xmlns:g3="urn:mpeg:mpeg21:dia:schema:gBSD:2003"
                exclude-result-prefixes="gbsd g3">
  <xsl:output method="xml" encoding="UTF-8" indent="no"/>

  <xsl:param name="MESH_LEVEL" select="'255'"/>
  <xsl:variable name="top" select="number($MESH_LEVEL)"/>

  <xsl:template match="gbsd:gBSDUnit | g3:gBSDUnit">
    <xsl:choose>
      <xsl:when test="@syntacticalLabel = ':FDP:Level' or @syntacticalLabel = ':FDP:Block'">
        <xsl:variable name="m" select="concat(' ', normalize-space(@marker), ' ')"/>
        <xsl:variable name="l" select="number(substring-before(substring-after($m, ' L'), ' '))"/>
        <xsl:if test="$l &lt;= $top"><xsl:copy-of select="."/></xsl:if>
      </xsl:when>
      <xsl:when test="@syntacticalLabel = ':FDP:Positions'">
        <xsl:variable name="m" select="concat(' ', normalize-space(@marker), ' ')"/>
        <xsl:variable name="p" select="number(substring-before(substring-after($m, ' P'), ' '))"/>
        <xsl:if test="$p = $top or $top &gt;= 255">
          <xsl:copy-of select="."/>
        </xsl:if>
      </xsl:when>
      <xsl:otherwise>
        <xsl:copy>
          <xsl:copy-of select="@*"/>
          <xsl:apply-templates/>
        </xsl:copy>
      </xsl:otherwise>
    </xsl:choose>
  </xsl:template>

  <xsl:template match="gbsd:Parameter | g3:Parameter">
    <xsl:variable name="v" select="number(*)"/>
    <xsl:copy>
      <xsl:copy-of select="@*"/>
      <xsl:for-each select="*">
        <xsl:copy>
          <xsl:copy-of select="@*"/>
          <xsl:choose>
            <xsl:when test="../@name = 'n_levels' and $v &gt; $top + 1">
              <xsl:value-of select="$top + 1"/>
            </xsl:when>
            <xsl:otherwise><xsl:value-of select="."/></xsl:otherwise>
          </xsl:choose>
        </xsl:copy>
      </xsl:for-each>
    </xsl:copy>
  </xsl:template>

  <xsl:template match="@* | node()">
    <xsl:copy>
      <xsl:apply-templates select="@* | node()"/>
    </xsl:copy>
  </xsl:template>
</xsl:stylesheet>
